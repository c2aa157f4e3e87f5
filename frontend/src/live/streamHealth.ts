/**
 * How the live stream itself is doing, as the health strip shows it: the batch rate this page
 * measures, the gateway's own report (`gateway` of a batch header or a state message: its
 * name, batches per second now against nominal, degraded and why), the endpoint in use and
 * the binary frames that could not be read.
 *
 * Batch rate [1/s] = (batches in the last RATE_WINDOW_MS - 1) / (newest - oldest arrival) of
 * those, 0 once no batch came for RATE_WINDOW_MS (the first batches of a window give no rate).
 */
import type { LiveGateway } from "./frameTypes";

export const RATE_WINDOW_MS = 2000;

/** Arrival times of the recent batches, and the rate they make. */
export class BatchRateMeter {
  private arrivals: number[] = []; // local ms, oldest first

  /** A batch arrived at local time `nowMs`. */
  mark(nowMs: number): void {
    this.arrivals.push(nowMs);
    this.trim(nowMs);
  }

  clear(): void {
    this.arrivals = [];
  }

  private trim(nowMs: number): void {
    let drop = 0;
    while (drop < this.arrivals.length && nowMs - this.arrivals[drop]! > RATE_WINDOW_MS) drop++;
    if (drop) this.arrivals = this.arrivals.slice(drop);
  }

  /** Batches per second over the last RATE_WINDOW_MS (null: too few to say). */
  rateHz(nowMs: number): number | null {
    this.trim(nowMs);
    const n = this.arrivals.length;
    if (n === 0) return 0;
    if (n < 3) return null;
    const spanMs = this.arrivals[n - 1]! - this.arrivals[0]!;
    return spanMs > 0 ? ((n - 1) * 1000) / spanMs : null;
  }
}

/** The gateway part of the health strip's live cell (null: no gateway reports itself). */
export interface GatewayCell {
  text: string; // "gateway-1 · 29.7/30 batches/s" or "gateway-1 degraded: reason · 14.2/30 batches/s"
  degraded: boolean;
}

function perS(v: number): string {
  return v >= 100 || Number.isInteger(v) ? v.toFixed(0) : v.toFixed(1);
}

export function gatewayCell(g: LiveGateway | null): GatewayCell | null {
  if (!g) return null;
  const rate = `${perS(g.rate_hz)}/${perS(g.nominal_rate_hz)} batches/s`;
  const state = g.degraded ? ` degraded: ${g.reason || "behind"}` : "";
  return { text: `${g.name}${state} · ${rate}`, degraded: g.degraded };
}

/** "29.8 batches/s" as this page measures it ("–" while too few arrived). */
export function measuredRate(rateHz: number | null): string {
  return rateHz === null ? "– batches/s" : `${perS(rateHz)} batches/s`;
}
