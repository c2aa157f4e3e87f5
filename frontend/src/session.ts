/**
 * Who is logged in, and whether the server answers. One instance for the app (`session`).
 *
 * The API client reports every 401 (-> the login page, keeping where the user was) and every
 * lost or recovered server; while the server is lost, /api/health is polled (backoff up to
 * 5 s) so the app notices by itself when it is back.
 */
import { ApiClient } from "./api/client";
import type { ApiError } from "./api/errors";
import type { Role, UserPublic } from "./api/types";
import { Observable } from "./observable";

export const ROLE_ORDER: readonly Role[] = ["viewer", "engineer", "operator", "admin"];

export function atLeast(role: Role | undefined, minimum: Role): boolean {
  if (!role) return false;
  return ROLE_ORDER.indexOf(role) >= ROLE_ORDER.indexOf(minimum);
}

export class Session extends Observable {
  user: UserPublic | null = null;
  checked = false; // /api/auth/me answered once
  serverReachable = true;
  serverError = "";
  expired = false; // a 401 took the user to the login page
  readonly api: ApiClient;
  private pollTimer: ReturnType<typeof setTimeout> | null = null;
  private pollDelayMs = 1000;

  constructor(fetchFn?: typeof fetch) {
    super();
    this.api = new ApiClient(
      {
        onUnauthorized: () => this.lost(),
        onServerReachable: (ok, err) => this.reachable(ok, err),
      },
      fetchFn,
    );
  }

  role(): Role | undefined {
    return this.user?.role;
  }

  can(minimum: Role): boolean {
    return atLeast(this.user?.role, minimum);
  }

  async load(): Promise<void> {
    try {
      this.user = await this.api.get("/api/auth/me", { noAuthRedirect: true });
    } catch {
      this.user = null;
    }
    this.checked = true;
    this.changed();
  }

  async login(username: string, password: string): Promise<UserPublic> {
    const res = await this.api.post("/api/auth/login", {
      body: { username, password },
      noAuthRedirect: true,
    });
    this.user = res.user;
    this.expired = false;
    this.checked = true;
    this.changed();
    return res.user;
  }

  async logout(): Promise<void> {
    try {
      await this.api.post("/api/auth/logout", { noAuthRedirect: true });
    } catch {
      /* the session is dropped here anyway */
    }
    this.user = null;
    this.changed();
  }

  /** The server said 401: the session expired or was revoked. */
  lost(): void {
    if (this.user !== null) this.expired = true;
    this.user = null;
    this.checked = true;
    this.changed();
  }

  private reachable(ok: boolean, err?: ApiError): void {
    if (ok) {
      if (!this.serverReachable) {
        this.serverReachable = true;
        this.serverError = "";
        this.pollDelayMs = 1000;
        if (this.pollTimer) clearTimeout(this.pollTimer);
        this.pollTimer = null;
        this.changed();
      }
      return;
    }
    this.serverError = err?.message ?? "server unreachable";
    if (this.serverReachable) {
      this.serverReachable = false;
      this.changed();
    }
    this.schedulePoll();
  }

  private schedulePoll(): void {
    if (this.pollTimer) return;
    this.pollTimer = setTimeout(async () => {
      this.pollTimer = null;
      try {
        await this.api.get("/api/health");
      } catch {
        this.pollDelayMs = Math.min(5000, this.pollDelayMs * 2);
        this.schedulePoll();
      }
    }, this.pollDelayMs);
  }
}
