/**
 * Users (admin): the accounts with their role, state, creation and last login; a form to
 * create one; per user: change the role, reset the password (their sessions end), deactivate
 * or reactivate. The server's rules (user name, password length, the last active admin) come
 * back as 422/409 answers naming the field, shown at that field or at that user's row.
 */
import { useEffect, useState } from "preact/hooks";
import { ApiError, placeFieldErrors } from "../api/errors";
import type { Role, UserAdminView } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { TextField } from "../components/TextField";
import { ROLE_ORDER } from "../session";
import type { Session } from "../session";

/** The server's rules (hils.app.schemas.users), said where they are typed. */
export const USERNAME_RULE = "letters, digits, _ . @ - (up to 64, starting with a letter or digit)";
export const PASSWORD_RULE = "8 to 1024 characters";
const ROLE_HINT = "viewer < engineer < operator < admin";
const CREATE_FIELDS = ["username", "role", "password"] as const;

function when(iso: string | null | undefined): string {
  return iso ? new Date(iso).toLocaleString() : "never";
}

/** A failed row action as the admin reads it: the last-admin 409 says what to do instead. */
function explain(e: unknown): unknown {
  if (e instanceof ApiError && e.kind === "conflict" && /last active admin/.test(e.message)) {
    return new ApiError(
      e.status,
      e.kind,
      "Refused: this is the last active admin — the console would be left without one. Make another user admin first.",
      e.fieldErrors,
      e.detail,
    );
  }
  return e;
}

export function UsersPage({ session }: { session: Session }) {
  const api = session.api;
  const [users, setUsers] = useState<UserAdminView[] | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [info, setInfo] = useState("");

  const load = async () => {
    try {
      setUsers(await api.get("/api/users"));
    } catch (e) {
      setError(e);
    }
  };
  useEffect(() => {
    void load();
  }, []);

  // the list is reloaded before the message is shown: "X is deactivated" never stands beside a
  // row that still says active
  const done = async (message: string) => {
    setError(null);
    await load();
    setInfo(message);
  };

  return (
    <main class="page" aria-labelledby="users-title">
      <div class="page-head">
        <h1 id="users-title">Users</h1>
        <span class="sub">Roles: {ROLE_HINT}. Users are deactivated, never deleted: runs and the audit log name them.</span>
      </div>
      <NewUserForm session={session} onCreated={(u) => done(`Created ${u.username} (${u.role}).`)} />
      {info ? (
        <p class="info" role="status" data-testid="users-info">
          {info}
        </p>
      ) : null}
      <ErrorText error={error} />
      {users === null ? (
        <p>Loading…</p>
      ) : (
        <table class="list" data-testid="user-list">
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Role</th>
              <th scope="col">State</th>
              <th scope="col">Created</th>
              <th scope="col">Last login</th>
              <th scope="col">Actions</th>
            </tr>
          </thead>
          <tbody>
            {users.map((u) => (
              <UserRow key={u.id} user={u} session={session} onDone={done} />
            ))}
          </tbody>
        </table>
      )}
    </main>
  );
}

function NewUserForm({ session, onCreated }: { session: Session; onCreated: (u: UserAdminView) => void }) {
  const [username, setUsername] = useState("");
  const [role, setRole] = useState<Role>("viewer");
  const [password, setPassword] = useState("");
  const [fields, setFields] = useState<Record<string, string>>({});
  const [error, setError] = useState<unknown>(null);
  const [busy, setBusy] = useState(false);

  const submit = async (ev: Event) => {
    ev.preventDefault();
    setBusy(true);
    setFields({});
    setError(null);
    try {
      const user = await session.api.post("/api/users", { body: { username, role, password } });
      setUsername("");
      setPassword("");
      setRole("viewer");
      onCreated(user);
    } catch (e) {
      if (e instanceof ApiError && Object.keys(e.fieldErrors).length) {
        const placed = placeFieldErrors(e.fieldErrors, CREATE_FIELDS);
        setFields(placed.fields);
        setError(placed.general.length ? new Error(placed.general.join("\n")) : null);
      } else {
        setError(e);
      }
    } finally {
      setBusy(false);
    }
  };

  return (
    <form class="user-form" onSubmit={submit} aria-labelledby="new-user-title" data-testid="new-user-form">
      <fieldset>
        <legend id="new-user-title">New user</legend>
        <div class="filters">
          <TextField
            name="username"
            label="User name"
            idPrefix="new-"
            value={username}
            onInput={setUsername}
            error={fields.username}
            hint={USERNAME_RULE}
            autoComplete="off"
          />
          <TextField name="role" label="Role" idPrefix="new-" type="select" value={role} onInput={(v) => setRole(v as Role)} error={fields.role}>
            {ROLE_ORDER.map((r) => (
              <option key={r} value={r}>
                {r}
              </option>
            ))}
          </TextField>
          <TextField
            name="password"
            label="Initial password"
            idPrefix="new-"
            type="password"
            value={password}
            onInput={setPassword}
            error={fields.password}
            hint={`${PASSWORD_RULE}; give it to the user`}
            autoComplete="new-password"
          />
          <div class="field">
            <span>&nbsp;</span>
            <button type="submit" class="primary" disabled={busy} data-testid="create-user">
              {busy ? "Creating…" : "Create user"}
            </button>
          </div>
        </div>
        <ErrorText error={error} />
      </fieldset>
    </form>
  );
}

interface RowProps {
  user: UserAdminView;
  session: Session;
  onDone: (message: string) => Promise<void>;
}

function UserRow({ user, session, onDone }: RowProps) {
  const api = session.api;
  const [error, setError] = useState<unknown>(null);
  const [resetting, setResetting] = useState(false);
  const [busy, setBusy] = useState(false);
  const [roleShown, setRoleShown] = useState<Role>(user.role);
  const self = session.user?.id === user.id;
  useEffect(() => setRoleShown(user.role), [user.role]);

  const act = async (what: () => Promise<string>) => {
    setBusy(true);
    setError(null);
    try {
      await onDone(await what());
    } catch (e) {
      setRoleShown(user.role);
      setError(explain(e));
    } finally {
      setBusy(false);
    }
  };

  const changeRole = (to: Role) => {
    setRoleShown(to);
    const lower = ROLE_ORDER.indexOf(to) < ROLE_ORDER.indexOf(user.role);
    const note = lower ? " They lose the rights of the higher role at their next request." : "";
    if (!window.confirm(`Change ${user.username}'s role from ${user.role} to ${to}?${note}`)) {
      setRoleShown(user.role);
      return;
    }
    void act(async () => {
      await api.patch("/api/users/{user_id}", { path: { user_id: user.id }, body: { role: to } });
      if (self) await session.load(); // an admin who stepped down: the pages follow the new role
      return `${user.username} is now ${to}.`;
    });
  };
  const deactivate = () => {
    const msg = `Deactivate ${user.username}? Their sessions end at once and they can no longer log in.${
      self ? " This is you: you will be logged out." : ""
    } Their runs and audit entries stay.`;
    if (!window.confirm(msg)) return;
    void act(async () => {
      await api.delete("/api/users/{user_id}", { path: { user_id: user.id } });
      return `${user.username} is deactivated; their sessions ended.`;
    });
  };
  const reactivate = () =>
    void act(async () => {
      await api.patch("/api/users/{user_id}", { path: { user_id: user.id }, body: { active: true } });
      return `${user.username} is active again (same password as before).`;
    });

  return (
    <>
      <tr data-testid={`user-${user.username}`} class={user.active ? "" : "inactive"}>
        <td>
          <strong>{user.username}</strong>
          {self ? <span class="sub"> (you)</span> : null}
        </td>
        <td>
          <label class="sr-only" for={`role-${user.id}`}>
            Role of {user.username}
          </label>
          <select
            id={`role-${user.id}`}
            value={roleShown}
            disabled={busy}
            onChange={(e) => changeRole((e.target as HTMLSelectElement).value as Role)}
            data-testid={`role-${user.username}`}
          >
            {ROLE_ORDER.map((r) => (
              <option key={r} value={r}>
                {r}
              </option>
            ))}
          </select>
        </td>
        <td data-testid={`state-${user.username}`}>{user.active ? "active" : <span class="state-off">inactive</span>}</td>
        <td>{when(user.created_at)}</td>
        <td>{when(user.last_login_at)}</td>
        <td>
          <div class="actions">
            <button type="button" class="small" disabled={busy} onClick={() => setResetting(!resetting)} aria-expanded={resetting}>
              Reset password
            </button>
            {user.active ? (
              <button type="button" class="small danger" disabled={busy} onClick={deactivate}>
                Deactivate
              </button>
            ) : (
              <button type="button" class="small" disabled={busy} onClick={reactivate}>
                Reactivate
              </button>
            )}
          </div>
        </td>
      </tr>
      {resetting ? (
        <tr class="row-form">
          <td colSpan={6}>
            <PasswordReset
              user={user}
              session={session}
              onDone={async (message) => {
                setResetting(false);
                await onDone(message);
              }}
              onCancel={() => setResetting(false)}
            />
          </td>
        </tr>
      ) : null}
      {error ? (
        <tr class="row-error">
          <td colSpan={6}>
            <ErrorText error={error} />
          </td>
        </tr>
      ) : null}
    </>
  );
}

interface ResetProps {
  user: UserAdminView;
  session: Session;
  onDone: (message: string) => Promise<void>;
  onCancel: () => void;
}

function PasswordReset({ user, session, onDone, onCancel }: ResetProps) {
  const [password, setPassword] = useState("");
  const [field, setField] = useState<string | undefined>();
  const [error, setError] = useState<unknown>(null);
  const [busy, setBusy] = useState(false);
  const self = session.user?.id === user.id;

  const submit = async (ev: Event) => {
    ev.preventDefault();
    setBusy(true);
    setField(undefined);
    setError(null);
    try {
      await session.api.patch("/api/users/{user_id}", { path: { user_id: user.id }, body: { password } });
      await onDone(`${user.username}'s password is set; their sessions ended, they log in with the new one.`);
    } catch (e) {
      if (e instanceof ApiError && e.fieldErrors.password) setField(e.fieldErrors.password);
      else setError(e);
    } finally {
      setBusy(false);
    }
  };

  return (
    <form class="row-form" onSubmit={submit} aria-label={`New password for ${user.username}`} data-testid={`reset-${user.username}`}>
      <div class="filters">
        <TextField
          name="password"
          label={`New password for ${user.username}`}
          idPrefix={`reset-${user.id}-`}
          type="password"
          value={password}
          onInput={setPassword}
          error={field}
          hint={PASSWORD_RULE}
          autoComplete="new-password"
        />
        <div class="field">
          <span>&nbsp;</span>
          <div class="actions">
            <button type="submit" class="primary" disabled={busy}>
              Set password and end {self ? "your" : "their"} sessions
            </button>
            <button type="button" onClick={onCancel}>
              Cancel
            </button>
          </div>
        </div>
      </div>
      <p class="hint">
        Every open session of {user.username} ends at once{self ? " (you will be logged out)" : ""}; tell them the new
        password.
      </p>
      <ErrorText error={error} />
    </form>
  );
}
