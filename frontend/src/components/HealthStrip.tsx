/**
 * The always-visible health strip: run state (with the start's phases), step time and deadline
 * misses, the CAN link and its error counters, the latched first trip cause, and the live link
 * with the data's age, the batch rate this page receives, the live gateway in use and its own
 * health (batches/s now vs nominal, "degraded: reason"). Every cell's words and colour come
 * from one derivation
 * (`LiveStore.status`, live/liveStatus.ts); text carries every state (colour only repeats it),
 * and a cell whose text is cut off shows it whole as a tooltip.
 */
import { useEffect, useState } from "preact/hooks";
import type { LiveStore } from "../live/store";
import { FALLBACK_NAME } from "../live/endpoints";
import { gatewayCell, measuredRate } from "../live/streamHealth";
import { useObservable } from "../observable";

function us(v: number | null | undefined): string {
  return v == null ? "–" : `${v.toFixed(0)} µs`;
}

function count(v: number | null | undefined): string {
  return v == null ? "–" : String(Math.round(v));
}

interface Props {
  store: LiveStore;
  canAck: boolean;
}

/** The stream part of the live cell: measured rate, the gateway (its own report, or the
 * endpoint's name), unreadable frames; and the whole of it with the endpoint's URL as a tooltip. */
function streamLine(store: LiveStore, streaming: boolean): { gateway: string; degraded: boolean; rest: string; title: string } {
  const gw = gatewayCell(store.streamGateway);
  const endpoint = store.link.endpoint ?? "";
  const gateway = gw ? gw.text : endpoint && endpoint !== FALLBACK_NAME ? `via ${endpoint}` : "";
  const rate = streaming ? measuredRate(store.streamRate.rateHz(store.nowMs())) : "";
  const stats = store.streamStats;
  const bad = stats?.badFrames ? `${stats.badFrames} unreadable frame${stats.badFrames > 1 ? "s" : ""}` : "";
  const rest = [rate, bad].filter(Boolean).join(" · ");
  const via = endpoint ? `endpoint ${endpoint}${store.link.url ? ` (${store.link.url})` : ""}` : "";
  const asked = stats?.maxSamplesPerS ? `asks ≤ ${stats.maxSamplesPerS} samples/s` : "";
  const stride = store.streamStride ? `stride ${store.streamStride}` : "";
  const title = [rest, gw?.text ?? "", via, asked, stride, bad && stats ? `last: ${stats.lastFrameError}` : ""]
    .filter(Boolean)
    .join(" · ");
  return { gateway, degraded: gw?.degraded ?? false, rest, title };
}

export function HealthStrip({ store, canAck }: Props) {
  useObservable(store);
  const [, tick] = useState(0);
  useEffect(() => {
    const id = setInterval(() => tick((n) => n + 1), 500);
    return () => clearInterval(id);
  }, []);
  const st = store.status();
  const stream = streamLine(store, st.streaming);
  const h = st.streaming ? store.health : {}; // a previous run's numbers never show as the present
  const misses = h.missed_periods ?? null;
  const warnings = store.alarms.filter((a) => a.level === "warning");
  const tripText = store.latched
    ? store.latched.text
    : store.liveTrip
      ? store.liveTrip.text
      : warnings.length
        ? `warning: ${warnings[0]!.text}`
        : "none";
  return (
    <section class="health" aria-label="Run health" data-testid="health-strip">
      <div class={`cell ${st.run.level}`} data-testid="run-state">
        <span class="k">Run</span>
        <span class="v" title={st.run.text}>
          {st.run.text}
        </span>
        {st.run.sub ? (
          <span class="sub" title={st.run.sub}>
            {st.run.sub}
          </span>
        ) : null}
      </div>
      <div class={`cell ${h.step_time_p99_us != null && h.step_time_p99_us > 800 ? "warn" : "neutral"}`}>
        <span class="k">Step time p99</span>
        <span class="v" data-testid="step-p99">{us(h.step_time_p99_us)}</span>
        <span class="sub" title={`lateness p99 ${us(h.lateness_p99_us)}`}>
          lateness p99 {us(h.lateness_p99_us)}
        </span>
      </div>
      <div class={`cell ${misses ? "warn" : "neutral"}`}>
        <span class="k">Deadline misses</span>
        <span class="v" data-testid="missed">{count(misses)}</span>
      </div>
      <div class={`cell ${st.can.level}`}>
        <span class="k">CAN link</span>
        <span class="v" data-testid="can-link" title={st.can.text}>
          {st.can.text}
        </span>
        <span class="sub" title={st.can.sub}>
          {st.can.sub}
        </span>
      </div>
      <div class={`cell trip ${store.latched || store.liveTrip ? "bad" : "neutral"}`} data-testid="first-trip">
        <span class="k">First trip (latched on the server)</span>
        <span class="v" title={tripText}>
          {tripText}
        </span>
        {store.latched ? (
          <span class="sub">
            {store.latched.t_s != null ? `t = ${store.latched.t_s.toFixed(3)} s · ` : ""}
            {store.latched.recovery ? `recovery: ${store.latched.recovery} · ` : ""}
            {store.latched.count > 1 ? `${store.latched.count} runs to acknowledge · ` : ""}
            {canAck ? (
              <button type="button" class="small" data-testid="ack-trip" onClick={() => void store.acknowledgeTrip()}>
                Acknowledge
              </button>
            ) : (
              "an operator acknowledges it"
            )}
            {store.ackError ? <span class="error"> {store.ackError}</span> : null}
          </span>
        ) : null}
      </div>
      <div class={`cell ${st.link.level}`} data-testid="live-link" data-level={st.link.level} aria-live="polite">
        <span class="k">Live data</span>
        <span class="v" title={st.link.text}>
          {st.link.text}
        </span>
        <span class="sub" data-testid="live-age" title={[st.link.sub, stream.title].filter(Boolean).join(" · ")}>
          {st.link.sub}
          {store.gapsSeen ? ` · ${store.gapsSeen} gap${store.gapsSeen > 1 ? "s" : ""}` : ""}
          {stream.rest ? ` · ${stream.rest}` : ""}
          {stream.gateway ? (
            <span data-testid="live-gateway" data-degraded={stream.degraded ? "true" : "false"}>
              {` · ${stream.gateway}`}
            </span>
          ) : null}
        </span>
      </div>
    </section>
  );
}
