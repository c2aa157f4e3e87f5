// The one Node API the tests read their binary fixtures with (the project has no @types/node).
declare module "node:fs" {
  export function readFileSync(path: URL | string): Uint8Array;
}
