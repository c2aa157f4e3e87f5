/** When the queue pages fetch GET /api/queue again: a key of the live `queue` that changes when
 * the queue does (its state, the running item and repetition, the counts), not on a heartbeat. */
import type { LiveStore } from "../live/store";

export function liveQueueKey(store: Pick<LiveStore, "queue">): string {
  const q = store.queue;
  if (!q) return "";
  const c = q.counts;
  return [q.state, q.reason, q.changed_at, q.item_id, q.repetition, q.run_id, c.queued, c.running, c.done, c.stopped].join("|");
}
