/** E-STOP: always in the header for operators, one click, no confirmation. */
import { useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import { ApiError } from "../api/errors";

export function EStop({ api }: { api: ApiClient }) {
  const [msg, setMsg] = useState("");
  const [busy, setBusy] = useState(false);
  const press = async () => {
    setBusy(true);
    try {
      const r = await api.post("/api/estop");
      setMsg(r.message);
    } catch (e) {
      setMsg(e instanceof ApiError ? `E-stop failed: ${e.message}` : "E-stop failed");
    } finally {
      setBusy(false);
      setTimeout(() => setMsg(""), 8000);
    }
  };
  return (
    <div class="estop-wrap">
      <button
        type="button"
        class="estop"
        onClick={press}
        aria-label="Emergency stop: torque off now"
        data-testid="estop"
        aria-busy={busy}
      >
        E-STOP
      </button>
      {msg ? (
        <span class="estop-msg" role="status">
          {msg}
        </span>
      ) : null}
    </div>
  );
}
