/**
 * Where a measured cycle came from: "measured: file, imported at … by …, reference signals".
 * `CycleProvenanceFor` fetches the cycle's detail (GET /api/cycles/{name}) and shows nothing
 * for a shipped cycle (provenance null).
 */
import { useEffect, useState } from "preact/hooks";
import type { ApiClient } from "../api/client";
import { FieldDataApi } from "./fieldApi";
import type { CycleProvenance } from "./types";

export function formatWhen(iso: string): string {
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleString(undefined, { dateStyle: "medium", timeStyle: "short" });
}

export function CycleProvenanceView({ provenance }: { provenance: CycleProvenance | null }) {
  if (!provenance) return null;
  return (
    <p class="cycle-provenance" data-testid="cycle-provenance">
      <span class="badge measured">measured</span> <span data-testid="provenance-file">{provenance.source_file}</span>{" "}
      <span class="hint">({provenance.source_format})</span>, imported {formatWhen(provenance.imported_at)} by {provenance.imported_by}; reference
      signals: <span data-testid="provenance-signals">{provenance.reference_signals.length ? provenance.reference_signals.join(", ") : "none"}</span>
    </p>
  );
}

export function CycleProvenanceFor({ api, cycle }: { api: ApiClient; cycle: string }) {
  const [provenance, setProvenance] = useState<CycleProvenance | null>(null);
  useEffect(() => {
    setProvenance(null);
    if (!cycle) return;
    let stop = false;
    new FieldDataApi(api)
      .cycle(cycle)
      .then((c) => !stop && setProvenance(c.provenance ?? null))
      .catch(() => {}); // the picker shows the cycle's facts anyway
    return () => {
      stop = true;
    };
  }, [cycle]);
  return <CycleProvenanceView provenance={provenance} />;
}
