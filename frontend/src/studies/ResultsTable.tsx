/** The results table: the server sorts and pages; headers with units; a row opens its point. */
import type { ResultColumn, ResultRow } from "../api/types";
import { columnHeader, columnKindText, columnLabel, columnUnit, exponentColumn, formatCell } from "./resultColumns";

interface Props {
  columns: ResultColumn[];
  rows: ResultRow[];
  total: number;
  sort: string;
  order: "asc" | "desc";
  offset: number;
  limit: number;
  selected: number | null;
  kept: Set<number> | null; // the parallel plot's filter (null: none): the rows outside it faded
  onSort: (column: string) => void;
  onPage: (offset: number) => void;
  onOpen: (index: number) => void;
}

/** A column name with line-break chances after "_" and "." (not inside a word). */
function breakable(text: string) {
  return text.split(/(?<=[_.])/).flatMap((part, i) => (i ? [<wbr key={i} />, part] : [part]));
}

export function ResultsTable({ columns, rows, total, sort, order, offset, limit, selected, kept, onSort, onPage, onOpen }: Props) {
  const last = Math.min(total, offset + rows.length);
  // a column's numbers alike: all in exponent form when one of them needs it
  const exponent = new Map(columns.map((c) => [c.name, exponentColumn(rows.map((r) => r[c.name]))]));
  return (
    <div class="results-table-wrap">
      <div class="table-scroll">
        <table class="list compact results-table" data-testid="results-table" data-total={total}>
          <thead>
            <tr>
              {columns.map((c) => (
                <th
                  key={c.name}
                  scope="col"
                  class={`col-${c.kind}`}
                  aria-sort={sort === c.name ? (order === "asc" ? "ascending" : "descending") : undefined}
                  title={`${columnKindText(c)}: ${columnHeader(c)}`}
                >
                  <button type="button" class="link sort" onClick={() => onSort(c.name)} data-column={c.name}>
                    <span class="col-name">{breakable(columnLabel(c.name))}</span>
                    {sort === c.name ? (order === "asc" ? " ▲" : " ▼") : ""}
                    {columnUnit(c) ? <span class="col-unit">{columnUnit(c)}</span> : null}
                  </button>
                </th>
              ))}
              <th scope="col">
                <span class="sr-only">Open</span>
              </th>
            </tr>
          </thead>
          <tbody>
            {rows.map((r) => {
              const index = Number(r.index);
              return (
                <tr key={index} data-index={index} class={`${selected === index ? "selected" : ""} ${r.status === "failed" ? "failed" : ""} ${kept && !kept.has(index) ? "filtered-out" : ""}`}>
                  {columns.map((c) => (
                    <td
                      key={c.name}
                      class={`${typeof r[c.name] === "number" ? "num" : ""} ${c.kind === "status" && r[c.name] ? `status ${r[c.name]}` : ""}`}
                      title={typeof r[c.name] === "number" ? String(r[c.name]) : c.name === "error" && r[c.name] ? String(r[c.name]) : undefined}
                    >
                      {formatCell(r[c.name], exponent.get(c.name))}
                    </td>
                  ))}
                  <td>
                    <button type="button" class="small" onClick={() => onOpen(index)} data-testid={`open-point-${index}`}>
                      Open
                    </button>
                  </td>
                </tr>
              );
            })}
          </tbody>
        </table>
      </div>
      <div class="pager">
        <span data-testid="results-range">
          {total === 0 ? "no points" : `points ${offset + 1}–${last} of ${total}`}
        </span>
        <button type="button" class="small" disabled={offset === 0} onClick={() => onPage(Math.max(0, offset - limit))}>
          Previous
        </button>
        <button type="button" class="small" disabled={offset + limit >= total} onClick={() => onPage(offset + limit)}>
          Next
        </button>
      </div>
    </div>
  );
}
