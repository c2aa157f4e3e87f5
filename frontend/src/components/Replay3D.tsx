/**
 * The 3D view replaying a recorded run on the page's time cursor: every cursor move puts the
 * machine where it was (POST /api/scene/replay), at most one request in flight, the newest
 * time wins. A live run owns the shared scene: then the server answers 409 and we say so.
 */
import { useEffect, useRef, useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import { ApiError } from "../api/errors";
import type { TimeCursor } from "../plots/cursor";
import { ViewerFrame } from "./ViewerFrame";

export function Replay3D({ api, runId, cursor }: { api: ApiClient; runId: string; cursor: TimeCursor }) {
  const [status, setStatus] = useState("Move the cursor over a plot to replay the machine at that time.");
  const pending = useRef<number | null>(null);
  const busy = useRef(false);

  useEffect(() => {
    let alive = true;
    const send = async () => {
      if (busy.current || pending.current === null) return;
      const t = pending.current;
      pending.current = null;
      busy.current = true;
      try {
        const r = await api.post("/api/scene/replay", { body: { run_id: runId, t_s: t } });
        if (alive) setStatus(`3D shows t = ${r.t_s.toFixed(2)} s of ${r.t_end_s.toFixed(1)} s (${r.machine ?? "machine"})`);
      } catch (e) {
        if (alive) setStatus(e instanceof ApiError ? `3D replay: ${e.message}` : "3D replay failed");
      } finally {
        busy.current = false;
        if (alive && pending.current !== null) void send();
      }
    };
    const off = cursor.listen((t) => {
      if (t === null) return;
      pending.current = t;
      void send();
    });
    return () => {
      alive = false;
      off();
    };
  }, [api, runId, cursor]);

  return (
    <div class="replay">
      <ViewerFrame title="3D replay" />
      <p class="hint" role="status" data-testid="replay-status">
        {status}
      </p>
    </div>
  );
}
