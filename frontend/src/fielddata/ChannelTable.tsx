/** The uploaded log's channels: name, unit, samples, rate, time span and value range. */
import type { LogChannel, LogUpload } from "./types";

const g = (v: number | null, digits = 4) => (v === null || !Number.isFinite(v) ? "–" : Number(v.toPrecision(digits)).toString());

export function formatBytes(n: number): string {
  if (n >= 1e9) return `${(n / 1e9).toFixed(2)} GB`;
  if (n >= 1e6) return `${(n / 1e6).toFixed(1)} MB`;
  if (n >= 1e3) return `${(n / 1e3).toFixed(1)} kB`;
  return `${n} B`;
}

export function ChannelTable({ upload }: { upload: LogUpload }) {
  return (
    <section class="channel-table" aria-labelledby="channels-title">
      <h2 id="channels-title">
        {upload.filename} <span class="badge">{upload.format}</span>
      </h2>
      <p class="hint" data-testid="upload-facts">
        {formatBytes(upload.size_bytes)} · {upload.duration_s.toFixed(2)} s · {upload.channels.length} channels · sha256{" "}
        <code title={upload.sha256}>{upload.sha256.slice(0, 12)}…</code>
      </p>
      <div class="table-scroll">
        <table class="list compact" data-testid="channel-table">
          <thead>
            <tr>
              <th scope="col">Channel</th>
              <th scope="col">Unit</th>
              <th scope="col">Samples</th>
              <th scope="col">Rate [Hz]</th>
              <th scope="col">Span [s]</th>
              <th scope="col">Min</th>
              <th scope="col">Max</th>
            </tr>
          </thead>
          <tbody>
            {upload.channels.map((c: LogChannel) => (
              <tr key={c.name} data-channel={c.name}>
                <td>{c.name}</td>
                <td>{c.unit || "–"}</td>
                <td class="num">{c.samples}</td>
                <td class="num">{g(c.rate_hz)}</td>
                <td class="num nowrap">
                  {g(c.start_s)} – {g(c.end_s)}
                </td>
                <td class="num">{g(c.min)}</td>
                <td class="num">{g(c.max)}</td>
              </tr>
            ))}
          </tbody>
        </table>
      </div>
    </section>
  );
}
