/** The study's saved versions (who changed it, when, and the design it had), fetched when opened. */
import { useState } from "preact/hooks";
import type { StudiesApi } from "../api/studies";
import type { StudyVersion } from "../api/types";
import { ErrorText } from "../components/ErrorText";
import { documentSummary } from "./studyDocument";

export function StudyVersions({ studies, studyId, version }: { studies: StudiesApi; studyId: number; version: number }) {
  const [rows, setRows] = useState<StudyVersion[] | null>(null);
  const [error, setError] = useState<unknown>(null);
  const load = () => {
    studies
      .versions(studyId)
      .then((v) => {
        setRows([...v].sort((a, b) => b.version - a.version));
        setError(null);
      })
      .catch(setError);
  };
  return (
    <details
      class="study-versions"
      data-testid="study-versions"
      onToggle={(e) => {
        if ((e.currentTarget as HTMLDetailsElement).open) load();
      }}
    >
      <summary>Versions (now {version})</summary>
      <ErrorText error={error} />
      {rows ? (
        <table class="list compact">
          <thead>
            <tr>
              <th scope="col">Version</th>
              <th scope="col">Changed by</th>
              <th scope="col">When</th>
              <th scope="col">Design</th>
              <th scope="col">Parameters</th>
            </tr>
          </thead>
          <tbody>
            {rows.map((v) => {
              const d = documentSummary(v.document);
              return (
              <tr key={v.version}>
                <td class="num">{v.version}</td>
                <td>{v.changed_by ?? "–"}</td>
                <td>{new Date(v.changed_at).toLocaleString()}</td>
                <td>
                  {d.design}
                  {d.samples !== undefined ? ` (${d.samples})` : ""}
                </td>
                <td>{d.keys.join(", ")}</td>
              </tr>
              );
            })}
          </tbody>
        </table>
      ) : null}
    </details>
  );
}
