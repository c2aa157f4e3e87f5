/** Campaigns: the list, with edit / duplicate / delete / start for the roles that may. */
import { useEffect, useState } from "preact/hooks";
import type { CampaignPublic } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { navigate, onLinkClick } from "../router";
import type { Session } from "../session";

export function CampaignsPage({ session }: { session: Session }) {
  const api = session.api;
  const [rows, setRows] = useState<CampaignPublic[] | null>(null);
  const [error, setError] = useState<unknown>(null);
  const [info, setInfo] = useState("");
  const canEdit = session.can("engineer");

  const load = async () => {
    try {
      setRows(await api.get("/api/campaigns"));
    } catch (e) {
      setError(e);
    }
  };
  useEffect(() => {
    void load();
  }, []);

  const act = async (what: () => Promise<void>) => {
    setError(null);
    setInfo("");
    try {
      await what();
    } catch (e) {
      setError(e);
    }
  };

  const duplicate = (c: CampaignPublic) =>
    act(async () => {
      const copy = await api.post("/api/campaigns/{campaign_id}/duplicate", { path: { campaign_id: c.id }, body: {} });
      navigate(`/campaigns/${copy.id}`);
    });
  const remove = (c: CampaignPublic) =>
    act(async () => {
      if (!window.confirm(`Delete campaign ${c.name}? Its runs keep their records.`)) return;
      await api.delete("/api/campaigns/{campaign_id}", { path: { campaign_id: c.id } });
      setInfo(`Deleted ${c.name}.`);
      await load();
    });
  const start = (c: CampaignPublic) =>
    act(async () => {
      const run = await api.post("/api/campaigns/{campaign_id}/runs", { path: { campaign_id: c.id } });
      setInfo(`Run ${run.id} of ${c.name} started (${run.mode}).`);
      navigate(`/runs/${encodeURIComponent(run.id)}`);
    });

  return (
    <main class="page" aria-labelledby="campaigns-title">
      <div class="page-head">
        <h1 id="campaigns-title">Campaigns</h1>
        {canEdit ? (
          <a class="button primary" href="/campaigns/new" onClick={onLinkClick} data-testid="new-campaign">
            New campaign
          </a>
        ) : null}
      </div>
      <ErrorText error={error} />
      {info ? <p class="info" role="status">{info}</p> : null}
      {rows === null ? (
        <p>Loading…</p>
      ) : rows.length === 0 ? (
        <p>No campaigns yet.</p>
      ) : (
        <table class="list" data-testid="campaign-list">
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Mode</th>
              <th scope="col">Machine</th>
              <th scope="col">Cycle</th>
              <th scope="col">Updated</th>
              <th scope="col">Actions</th>
            </tr>
          </thead>
          <tbody>
            {rows.map((c) => {
              const mayStart = c.mode === "hils" ? session.can("operator") : session.can("engineer");
              return (
                <tr key={c.id} data-campaign={c.name}>
                  <td>
                    <a href={`/campaigns/${c.id}`} onClick={onLinkClick}>
                      {c.name}
                    </a>
                    {c.description ? <div class="sub">{c.description}</div> : null}
                  </td>
                  <td>{c.mode}</td>
                  <td>{c.machine}</td>
                  <td>{c.cycle}</td>
                  <td>{new Date(c.updated_at).toLocaleString()}</td>
                  <td>
                    <div class="actions">
                    <a href={`/campaigns/${c.id}`} onClick={onLinkClick}>
                      {canEdit ? "Edit" : "View"}
                    </a>
                    <a href={`/campaigns/${c.id}/history`} onClick={onLinkClick} data-testid={`history-${c.name}`}>
                      History
                    </a>
                    {canEdit ? (
                      <button type="button" class="small" onClick={() => duplicate(c)}>
                        Duplicate
                      </button>
                    ) : null}
                    {mayStart ? (
                      <button type="button" class="small" onClick={() => start(c)} data-testid={`start-${c.name}`}>
                        Start {c.mode === "hils" ? "HILS" : "simulation"} run
                      </button>
                    ) : null}
                    {canEdit ? (
                      <button type="button" class="small danger" onClick={() => remove(c)}>
                        Delete
                      </button>
                    ) : null}
                    </div>
                  </td>
                </tr>
              );
            })}
          </tbody>
        </table>
      )}
    </main>
  );
}
