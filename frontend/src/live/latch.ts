/** The server's trip latch as the console shows it (`latch` of hello and the state message). */
import type { LiveLatch } from "./messages";

/** The server's trip latch as the console shows it (cleared only by an acknowledgement). */
export interface LatchedTrip {
  run_id: string;
  text: string;
  t_s: number | null;
  recovery: string; // the bench fault's recovery step ("" when the trip is not a bench fault)
  count: number; // tripped runs waiting for an acknowledgement
}

export function latchFrom(latch: LiveLatch | null | undefined): LatchedTrip | null {
  if (!latch) return null;
  const faults = Object.entries(latch.bench_faults ?? {});
  const fault = faults.length ? ` · ${faults.map(([d, f]) => `${d} ${f.name}: ${f.meaning}`).join("; ")}` : "";
  return {
    run_id: latch.run_id,
    text: `${latch.first_trip?.cause ?? latch.cause} (run ${latch.run_id}, ${latch.status})${fault}`,
    t_s: latch.first_trip?.t_s ?? null,
    recovery: faults.map(([, f]) => f.recovery).join("; "),
    count: latch.count,
  };
}
