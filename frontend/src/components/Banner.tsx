/** Connection problems, said in words: the server or the live link is lost, and retrying. */
import type { LiveStore } from "../live/store";
import { useObservable } from "../observable";
import type { Session } from "../session";

export function ConnectionBanner({ session, store }: { session: Session; store: LiveStore | null }) {
  useObservable(session);
  useObservable(store);
  if (!session.serverReachable) {
    return (
      <div class="banner bad" role="alert" data-testid="server-lost">
        Server unreachable — retrying by itself. {session.serverError || "No answer."} A run keeps going under
        the real-time worker's and the bench watchdog's supervision.
      </div>
    );
  }
  if (store && (store.link.state === "lost" || store.link.state === "connecting") && store.link.attempt > 0) {
    return (
      <div class="banner warn" role="alert" data-testid="live-lost">
        Live link lost ({store.link.reason || "closed"}) — reconnecting
        {store.link.retryInMs !== null ? ` in ${(store.link.retryInMs / 1000).toFixed(1)} s` : "…"} (attempt{" "}
        {store.link.attempt}). Plots resume when it is back; the gap is marked.
      </div>
    );
  }
  return null;
}
