/** Login: user name and password; the server sets the session cookie. */
import { useState } from "preact/hooks";
import type { Session } from "../session";
import { ErrorText } from "../components/ErrorText";
import { ApiError } from "../api/errors";

export function LoginPage({ session, onDone }: { session: Session; onDone: () => void }) {
  const [username, setUsername] = useState("");
  const [password, setPassword] = useState("");
  const [error, setError] = useState<unknown>(null);
  const [busy, setBusy] = useState(false);
  const submit = async (ev: Event) => {
    ev.preventDefault();
    setBusy(true);
    setError(null);
    try {
      await session.login(username.trim(), password);
      onDone();
    } catch (e) {
      setError(e instanceof ApiError && e.kind === "unauthorized" ? new Error("Wrong user name or password.") : e);
    } finally {
      setBusy(false);
    }
  };
  return (
    <main class="login">
      <form onSubmit={submit} aria-labelledby="login-title" data-testid="login-form">
        <h1 id="login-title">HILS console</h1>
        <p class="sub">Excavator swing motor · hardware in the loop</p>
        {session.expired ? (
          <p class="info" role="status">
            Your session ended; log in again.
          </p>
        ) : null}
        <label class="field">
          <span>User name</span>
          <input name="username" autoComplete="username" value={username} required onInput={(e) => setUsername((e.target as HTMLInputElement).value)} />
        </label>
        <label class="field">
          <span>Password</span>
          <input
            name="password"
            type="password"
            autoComplete="current-password"
            value={password}
            required
            onInput={(e) => setPassword((e.target as HTMLInputElement).value)}
          />
        </label>
        <button type="submit" class="primary" disabled={busy}>
          {busy ? "Logging in…" : "Log in"}
        </button>
        <ErrorText error={error} />
      </form>
    </main>
  );
}
