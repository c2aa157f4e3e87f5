/** The study's saved versions (who changed it, when, and the design it had), fetched when opened. */
import { useState } from "preact/hooks";
import type { StudiesApi, StudyVersion } from "../api/studies";
import { ErrorText } from "../components/ErrorText";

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
            {rows.map((v) => (
              <tr key={v.version}>
                <td class="num">{v.version}</td>
                <td>{v.changed_by ?? "–"}</td>
                <td>{new Date(v.changed_at).toLocaleString()}</td>
                <td>
                  {v.document.space.design}
                  {v.document.space.samples !== undefined ? ` (${v.document.space.samples})` : ""}
                </td>
                <td>{v.document.parameters.map((p) => p.key).join(", ")}</td>
              </tr>
            ))}
          </tbody>
        </table>
      ) : null}
    </details>
  );
}
