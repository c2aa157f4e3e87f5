/**
 * A small TOML writer and reader for the mapping file's structure only: tables and sub-tables
 * (`[inputs.boom_pilot_Pa]`), and keys whose values are strings, numbers, booleans or arrays of
 * those. Not a general TOML parser (no inline tables, multi-line strings, dates): the server's
 * mapping files use nothing else, and a line this reader cannot read is an error naming it.
 */

export type TomlValue = string | number | boolean | TomlValue[] | TomlTable;
export interface TomlTable {
  [key: string]: TomlValue;
}

const BARE_KEY = /^[A-Za-z0-9_-]+$/;

function key(k: string): string {
  return BARE_KEY.test(k) ? k : JSON.stringify(k);
}

function scalar(v: TomlValue): string {
  if (typeof v === "string") return JSON.stringify(v); // TOML basic strings share JSON's escapes
  if (typeof v === "boolean") return v ? "true" : "false";
  if (typeof v === "number") {
    if (!Number.isFinite(v)) return Number.isNaN(v) ? "nan" : v > 0 ? "inf" : "-inf";
    return Number.isInteger(v) && Math.abs(v) < 1e15 ? `${v}` : String(v);
  }
  if (Array.isArray(v)) return `[${v.map(scalar).join(", ")}]`;
  throw new Error("a table inside an array is not written by this TOML writer");
}

const isTable = (v: unknown): v is TomlTable => typeof v === "object" && v !== null && !Array.isArray(v);

/** TOML text of `table`: its own keys first, then each sub-table under its dotted header. */
export function writeToml(table: TomlTable, header: string[] = []): string {
  const lines: string[] = [];
  const scalars = Object.entries(table).filter(([, v]) => v !== undefined && !isTable(v));
  const tables = Object.entries(table).filter(([, v]) => isTable(v)) as [string, TomlTable][];
  if (header.length && (scalars.length || !tables.length)) lines.push(`[${header.map(key).join(".")}]`);
  for (const [k, v] of scalars) lines.push(`${key(k)} = ${scalar(v)}`);
  const out = [lines.join("\n")];
  for (const [k, sub] of tables) out.push(writeToml(sub, [...header, k]));
  return `${out.filter(Boolean).join("\n\n")}${header.length ? "" : "\n"}`;
}

export class TomlError extends Error {}

/** Split `a."b c".d` into its keys. */
function dottedKeys(text: string, line: number): string[] {
  const keys: string[] = [];
  let rest = text.trim();
  while (rest) {
    let m: RegExpMatchArray | null;
    if (rest.startsWith('"')) {
      m = rest.match(/^"((?:[^"\\]|\\.)*)"/);
      if (!m) throw new TomlError(`line ${line}: unterminated quoted key`);
      keys.push(JSON.parse(m[0]) as string);
    } else if (rest.startsWith("'")) {
      m = rest.match(/^'([^']*)'/);
      if (!m) throw new TomlError(`line ${line}: unterminated quoted key`);
      keys.push(m[1]!);
    } else {
      m = rest.match(/^[A-Za-z0-9_-]+/);
      if (!m) throw new TomlError(`line ${line}: cannot read the key "${text.trim()}"`);
      keys.push(m[0]);
    }
    rest = rest.slice(m[0].length).trim();
    if (!rest) break;
    if (!rest.startsWith(".")) throw new TomlError(`line ${line}: cannot read the key "${text.trim()}"`);
    rest = rest.slice(1).trim();
  }
  if (!keys.length) throw new TomlError(`line ${line}: empty key`);
  return keys;
}

/** One value at the start of `text`; returns it and what follows it. */
function readValue(text: string, line: number): [TomlValue, string] {
  const t = text.trimStart();
  if (t.startsWith('"')) {
    const m = t.match(/^"((?:[^"\\]|\\.)*)"/);
    if (!m) throw new TomlError(`line ${line}: unterminated string`);
    return [JSON.parse(m[0]) as string, t.slice(m[0].length)];
  }
  if (t.startsWith("'")) {
    const m = t.match(/^'([^']*)'/);
    if (!m) throw new TomlError(`line ${line}: unterminated string`);
    return [m[1]!, t.slice(m[0].length)];
  }
  if (t.startsWith("[")) {
    const items: TomlValue[] = [];
    let rest = t.slice(1).trimStart();
    while (!rest.startsWith("]")) {
      if (!rest) throw new TomlError(`line ${line}: unterminated array (one line only)`);
      const [v, after] = readValue(rest, line);
      items.push(v);
      rest = after.trimStart();
      if (rest.startsWith(",")) rest = rest.slice(1).trimStart();
      else if (!rest.startsWith("]")) throw new TomlError(`line ${line}: expected "," or "]" in an array`);
    }
    return [items, rest.slice(1)];
  }
  const m = t.match(/^[^\s,\]#]+/);
  if (!m) throw new TomlError(`line ${line}: missing value`);
  const word = m[0];
  const rest = t.slice(word.length);
  if (word === "true" || word === "false") return [word === "true", rest];
  if (word === "inf" || word === "+inf") return [Number.POSITIVE_INFINITY, rest];
  if (word === "-inf") return [Number.NEGATIVE_INFINITY, rest];
  if (word === "nan" || word === "+nan" || word === "-nan") return [Number.NaN, rest];
  const n = Number(word.replace(/_/g, ""));
  if (word.replace(/_/g, "") === "" || Number.isNaN(n)) throw new TomlError(`line ${line}: cannot read the value "${word}"`);
  return [n, rest];
}

function tableAt(root: TomlTable, keys: string[], line: number): TomlTable {
  let t = root;
  for (const k of keys) {
    const next = t[k];
    if (next === undefined) t[k] = {};
    else if (!isTable(next)) throw new TomlError(`line ${line}: "${k}" is a value, not a table`);
    t = t[k] as TomlTable;
  }
  return t;
}

/** The tables and values of `text`; a TomlError names the line it cannot read. */
export function readToml(text: string): TomlTable {
  const root: TomlTable = {};
  let current = root;
  text.split(/\r?\n/).forEach((raw, i) => {
    const line = i + 1;
    const s = raw.trim();
    if (!s || s.startsWith("#")) return;
    if (s.startsWith("[[")) throw new TomlError(`line ${line}: arrays of tables are not part of a mapping file`);
    if (s.startsWith("[")) {
      const m = s.match(/^\[([^\]]+)\]\s*(#.*)?$/);
      if (!m) throw new TomlError(`line ${line}: cannot read the table header ${s}`);
      current = tableAt(root, dottedKeys(m[1]!, line), line);
      return;
    }
    const eq = findEquals(s);
    if (eq < 0) throw new TomlError(`line ${line}: expected key = value`);
    const keys = dottedKeys(s.slice(0, eq), line);
    const [value, rest] = readValue(s.slice(eq + 1), line);
    const after = rest.trim();
    if (after && !after.startsWith("#")) throw new TomlError(`line ${line}: unexpected "${after}" after the value`);
    const table = tableAt(current, keys.slice(0, -1), line);
    const last = keys.at(-1)!;
    if (last in table) throw new TomlError(`line ${line}: "${keys.join(".")}" is defined twice`);
    table[last] = value;
  });
  return root;
}

/** The index of the `=` that ends the key (not one inside a quoted key). */
function findEquals(s: string): number {
  let quote = "";
  for (let i = 0; i < s.length; i++) {
    const c = s[i]!;
    if (quote) {
      if (c === "\\" && quote === '"') i++;
      else if (c === quote) quote = "";
    } else if (c === '"' || c === "'") quote = c;
    else if (c === "=") return i;
  }
  return -1;
}
