/**
 * How many samples per second this viewer asks of the live stream (`max_samples_per_s`):
 * about two points per pixel column of the widest live plot over its time window,
 *
 *   max_samples_per_s = min(MAX_SAMPLES_PER_S, ceil(POINTS_PER_PIXEL * plot_width_px / window_s))
 *
 * e.g. 800 px over a 20 s window -> 80 /s. The server makes its stride for this viewer
 * max(hub stride, ceil(row_rate_hz / max_samples_per_s)), on the run's own row grid, so a
 * narrow plot or a long window costs the server and the page fewer rows, and the plots lose
 * nothing they could draw (their own min/max decimation is to ~2 points per column too).
 */

/** Points per pixel column the plots' min/max decimation draws. */
export const POINTS_PER_PIXEL = 2;
/** The hub's own samples_per_s: asking more would not get more [1/s]. */
export const MAX_SAMPLES_PER_S = 200;

/**
 * `max_samples_per_s` for a plot `plotWidthPx` CSS pixels wide showing `windowS` seconds
 * (null when either is not known yet: the server's default).
 */
export function maxSamplesPerS(plotWidthPx: number, windowS: number): number | null {
  if (!(plotWidthPx > 0) || !(windowS > 0) || !Number.isFinite(plotWidthPx) || !Number.isFinite(windowS)) return null;
  return Math.min(MAX_SAMPLES_PER_S, Math.max(1, Math.ceil((POINTS_PER_PIXEL * plotWidthPx) / windowS)));
}
