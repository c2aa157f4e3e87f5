import { describe, expect, it, vi } from "vitest";
import { ApiClient, buildUrl } from "../src/api/client";
import { ApiError, errorFrom, fieldErrorsOf, placeFieldErrors } from "../src/api/errors";

function reply(status: number, body?: unknown): Response {
  return new Response(body === undefined ? null : JSON.stringify(body), {
    status,
    headers: { "content-type": "application/json" },
  });
}

function client(fetchImpl: (url: string, init?: RequestInit) => Promise<Response>) {
  const hooks = { onUnauthorized: vi.fn(), onServerReachable: vi.fn() };
  const api = new ApiClient(hooks, fetchImpl as typeof fetch);
  return { api, hooks };
}

async function failure(p: Promise<unknown>): Promise<ApiError> {
  try {
    await p;
  } catch (e) {
    expect(e).toBeInstanceOf(ApiError);
    return e as ApiError;
  }
  throw new Error("expected a failure");
}

describe("ApiClient", () => {
  it("builds paths and queries from the schema's templates", async () => {
    const calls: Array<[string, RequestInit | undefined]> = [];
    const { api } = client(async (url, init) => {
      calls.push([url, init]);
      return reply(200, { run_id: "r1", time_s: [], signals: {} });
    });
    await api.get("/api/runs/{run_id}/trace", {
      path: { run_id: "r 1" },
      query: { signals: "a,b", max_points: 500, t0: null },
    });
    expect(calls[0]![0]).toBe("/api/runs/r%201/trace?signals=a%2Cb&max_points=500");
    expect(calls[0]![1]!.credentials).toBe("same-origin");
    expect(buildUrl("/api/runs/{run_id}/export", { run_id: "x" }, { format: "csv" })).toBe(
      "/api/runs/x/export?format=csv",
    );
    expect(() => buildUrl("/api/runs/{run_id}", {})).toThrow(/run_id/);
  });

  it("sends JSON bodies and returns the parsed answer", async () => {
    let sent: RequestInit | undefined;
    const { api, hooks } = client(async (_url, init) => {
      sent = init;
      return reply(201, { id: 3, name: "c" });
    });
    const out = await api.post("/api/campaigns", {
      body: { campaign: { name: "c", machine: "m", cycle: "y" } },
    });
    expect(out).toMatchObject({ id: 3 });
    expect(sent!.method).toBe("POST");
    expect(JSON.parse(String(sent!.body))).toMatchObject({ campaign: { name: "c" } });
    expect(hooks.onServerReachable).toHaveBeenCalledWith(true);
  });

  it("401 -> the login page (onUnauthorized), except for the login form itself", async () => {
    const { api, hooks } = client(async () => reply(401, { detail: "not logged in" }));
    const err = await failure(api.get("/api/runs"));
    expect(err.kind).toBe("unauthorized");
    expect(hooks.onUnauthorized).toHaveBeenCalledTimes(1);
    await failure(api.post("/api/auth/login", { body: { username: "a", password: "b" }, noAuthRedirect: true }));
    expect(hooks.onUnauthorized).toHaveBeenCalledTimes(1);
  });

  it("403 -> a message saying the role may not do it", async () => {
    const { api, hooks } = client(async () =>
      reply(403, { detail: "needs role operator or above (you are viewer)" }),
    );
    const err = await failure(api.post("/api/estop"));
    expect(err.kind).toBe("forbidden");
    expect(err.message).toBe("Not allowed: needs role operator or above (you are viewer)");
    expect(hooks.onUnauthorized).not.toHaveBeenCalled();
  });

  it("409 -> a conflict with the server's reason", async () => {
    const { api } = client(async () => reply(409, { detail: "HILS run 20250101-x is active on the bench" }));
    const err = await failure(api.post("/api/campaigns/{campaign_id}/runs", { path: { campaign_id: 1 } }));
    expect(err.kind).toBe("conflict");
    expect(err.status).toBe(409);
    expect(err.message).toContain("is active on the bench");
  });

  it("422 -> field errors keyed by the dotted field", async () => {
    const body = {
      detail: [
        { loc: ["body", "solver", "dt_s"], field: "solver.dt_s", msg: "must be between 1e-05 and 0.01", type: "value_error" },
        { loc: ["body", "machine_overrides", "motor.rotor_inertia_kg_m2"], field: "machine_overrides.motor.rotor_inertia_kg_m2", msg: "must be > 0" },
        { loc: ["body", "campaign", "repetitions"], msg: "Input should be a valid integer" },
      ],
    };
    const { api } = client(async () => reply(422, body));
    const err = await failure(api.put("/api/campaigns/{campaign_id}", { path: { campaign_id: 2 }, body: {} as never }));
    expect(err.kind).toBe("validation");
    expect(err.fieldErrors).toEqual({
      "solver.dt_s": "must be between 1e-05 and 0.01",
      "machine_overrides.motor.rotor_inertia_kg_m2": "must be > 0",
      "campaign.repetitions": "Input should be a valid integer",
    });
    expect(err.message).toContain("solver.dt_s: must be between");
  });

  it("maps field errors onto the form's inputs", () => {
    const errors = fieldErrorsOf({
      detail: [
        { field: "solver.dt_s", msg: "too big" },
        { field: "limits.motor_speed.trip_rad_per_s", msg: "above the bench rating" },
        { field: "machine_overrides", msg: "unknown key" },
        { field: "campaign", msg: "cannot be checked" },
      ],
    });
    const placed = placeFieldErrors(errors, [
      "campaign.name",
      "solver.dt_s",
      "limits.motor_speed",
      "machine_overrides.motor.rotor_inertia_kg_m2",
    ]);
    expect(placed.fields["solver.dt_s"]).toBe("too big");
    expect(placed.fields["limits.motor_speed"]).toBe("trip_rad_per_s: above the bench rating");
    expect(placed.fields["machine_overrides.motor.rotor_inertia_kg_m2"]).toBe("unknown key");
    expect(placed.fields["campaign.name"]).toBe("cannot be checked");
    expect(placed.general).toEqual([]);
    expect(placeFieldErrors({ other: "x" }, ["a"]).general).toEqual(["other: x"]);
  });

  it("network loss -> 'network' error and server lost; the next answer -> server back", async () => {
    let down = true;
    const { api, hooks } = client(async () => {
      if (down) throw new TypeError("Failed to fetch");
      return reply(200, { status: "ok" });
    });
    const err = await failure(api.get("/api/health"));
    expect(err.kind).toBe("network");
    expect(err.status).toBe(0);
    expect(hooks.onServerReachable).toHaveBeenLastCalledWith(false, err);
    down = false;
    await api.get("/api/health");
    expect(hooks.onServerReachable).toHaveBeenLastCalledWith(true);
  });

  it("a proxy's 502 also means the server is lost; 500 does not", async () => {
    let status = 502;
    const { api, hooks } = client(async () => reply(status, { detail: "bad gateway" }));
    expect((await failure(api.get("/api/health"))).kind).toBe("unavailable");
    expect(hooks.onServerReachable).toHaveBeenLastCalledWith(false, expect.any(ApiError));
    status = 500;
    expect((await failure(api.get("/api/health"))).kind).toBe("server");
    expect(hooks.onServerReachable).toHaveBeenLastCalledWith(true);
  });

  it("bodies that are not JSON still give a readable error", () => {
    expect(errorFrom(500, null).message).toMatch(/server failed/);
    expect(errorFrom(404, { detail: "no run x" }).message).toBe("no run x");
  });
});
