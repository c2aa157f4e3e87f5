/** The mapping as a TOML file: download it from the form, load a form from one. */
import { formOfMapping, type MappingForm } from "./mappingForm";
import { readToml, type TomlTable, writeToml } from "./mappingToml";
import type { Mapping } from "./types";

/** The TOML text of a mapping (sections in the file's order, empty ones left out). */
export function mappingToml(mapping: Mapping): string {
  const table: TomlTable = {};
  for (const section of ["source", "resample", "machine", "inputs", "outputs"] as const) {
    const v = mapping[section] as unknown as TomlTable;
    if (v && Object.keys(v).length) table[section] = v;
  }
  return writeToml(table);
}

/** The form of a mapping TOML file (a TomlError names the line it cannot read). */
export function formOfToml(text: string): MappingForm {
  return formOfMapping(readToml(text));
}

/** Let the browser save `text` as `filename`. */
export function downloadText(text: string, filename: string, type = "application/toml"): void {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}
