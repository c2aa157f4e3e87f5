/**
 * The studies REST API (issue 16), hand-typed against the agreed contract until the backend's
 * OpenAPI schema lands and `npm run gen:api` takes over (then these become aliases in types.ts
 * and the calls go through the typed `api.get/post/...`). Same cookie, errors and hooks as the
 * generated client (ApiClient.untyped).
 */
import { buildUrl, type ApiClient } from "./client";
import type { CampaignPublic } from "./types";

export type StudyDesign = "grid" | "list" | "random" | "lhs" | "sobol" | "montecarlo" | "saltelli" | "morris";
export type StudyScale = "linear" | "log";
export type StudyDistribution = "uniform" | "normal" | "lognormal" | "triangular";
export type StudyState = "idle" | "running" | "cancelling" | "completed" | "cancelled" | "failed" | "interrupted";

export interface StudyParameter {
  key: string;
  values?: number[];
  min?: number;
  max?: number;
  levels?: number;
  scale?: StudyScale;
  distribution?: StudyDistribution;
  mean?: number;
  std?: number;
  median?: number;
  sigma?: number;
  mode?: number;
}

export interface StudyDocument {
  study: { name: string; description: string; campaign: string };
  space: { design: StudyDesign; samples?: number; seed: number };
  parameters: StudyParameter[];
  outputs: { figures: string[]; assessments: boolean; trace_signals: string[]; trace_every_s: number };
  execution: { points_per_task: number };
}

export interface StudyProgress {
  total: number;
  done: number;
  failed: number;
  resumed: number;
  elapsed_s: number;
  rate_per_min: number;
  eta_s: number | null;
  workers: number;
}

export interface StudyPublic {
  id: number;
  name: string;
  description: string;
  campaign_name: string;
  document: StudyDocument;
  version: number;
  points: number; // the design's size
  created_by: string | null;
  created_at: string;
  updated_at: string;
  state: StudyState;
  progress: StudyProgress | null;
  error: string | null;
  started_at: string | null;
  ended_at: string | null;
}

export interface StudyVersion {
  version: number;
  changed_by: string | null;
  changed_at: string;
  document: StudyDocument;
}

/** One parameter a study may vary (GET /api/study-parameters?campaign=). */
export interface StudyParameterInfo {
  key: string;
  unit: string;
  description: string;
  minimum: number | null;
  maximum: number | null;
  default: number | null;
  positive: boolean;
  value: number | null; // the campaign's value
}

export type ResultColumnKind = "index" | "status" | "text" | "parameter" | "figure" | "assessment" | "result";

export interface ResultColumn {
  name: string; // "index", "status", "error", "wall_s", "verdict", "p:<key>", "f:<figure>", "a:<id>", "r:<id>"
  kind: ResultColumnKind;
  unit: string | null;
}

export type ResultRow = Record<string, number | string | boolean | null>;

export interface StudyResults {
  columns: ResultColumn[];
  rows: ResultRow[];
  total: number;
}

export interface ResultsQuery {
  sort?: string;
  order?: "asc" | "desc";
  limit?: number;
  offset?: number;
}

export interface StudyPoint {
  index: number;
  status: string;
  error: string | null;
  values: Record<string, number>;
  figures: Record<string, number | null>;
  assessments: Record<string, { measured: number | null; result: string }>;
  verdict: string | null;
  trace: ({ time_s: number[] } & Record<string, number[]>) | null;
}

export interface SensitivityEntry {
  parameter: string;
  S1?: number | null;
  S1_conf?: number | null;
  ST?: number | null;
  ST_conf?: number | null;
  mu_star?: number | null;
  mu_star_conf?: number | null;
  sigma?: number | null;
}

export interface StudySensitivity {
  method: string; // "sobol" | "morris" | "none" | ...
  note: string;
  outputs: Record<string, SensitivityEntry[]>;
}

/** The calls of the Studies page. */
export class StudiesApi {
  constructor(private readonly api: ApiClient) {}

  list(): Promise<StudyPublic[]> {
    return this.api.untyped("get", "/api/studies");
  }
  get(id: number): Promise<StudyPublic> {
    return this.api.untyped("get", `/api/studies/${id}`);
  }
  create(document: StudyDocument): Promise<StudyPublic> {
    return this.api.untyped("post", "/api/studies", { body: { document } });
  }
  update(id: number, document: StudyDocument, expected_version: number): Promise<StudyPublic> {
    return this.api.untyped("put", `/api/studies/${id}`, { body: { document, expected_version } });
  }
  remove(id: number): Promise<void> {
    return this.api.untyped("delete", `/api/studies/${id}`);
  }
  versions(id: number): Promise<StudyVersion[]> {
    return this.api.untyped("get", `/api/studies/${id}/versions`);
  }
  parameters(campaign: string): Promise<StudyParameterInfo[]> {
    return this.api.untyped("get", buildUrl("/api/study-parameters", undefined, { campaign }));
  }
  run(id: number, fresh: boolean): Promise<StudyPublic> {
    return this.api.untyped("post", `/api/studies/${id}/run`, { body: { fresh } });
  }
  cancel(id: number): Promise<StudyPublic> {
    return this.api.untyped("post", `/api/studies/${id}/cancel`);
  }
  results(id: number, q: ResultsQuery = {}, signal?: AbortSignal): Promise<StudyResults> {
    const url = buildUrl(`/api/studies/${id}/results`, undefined, { ...q });
    return this.api.untyped("get", url, signal ? { signal } : {});
  }
  point(id: number, index: number): Promise<StudyPoint> {
    return this.api.untyped("get", `/api/studies/${id}/points/${index}`);
  }
  campaignFromPoint(id: number, index: number, name: string, description = ""): Promise<CampaignPublic> {
    return this.api.untyped("post", `/api/studies/${id}/points/${index}/campaign`, { body: { name, description } });
  }
  sensitivity(id: number): Promise<StudySensitivity> {
    return this.api.untyped("get", `/api/studies/${id}/sensitivity`);
  }
  /** Download links (the browser sends the cookie). */
  links(id: number): { csv: string; parquet: string; toml: string } {
    return {
      csv: this.api.href(`/api/studies/${id}/results.csv`),
      parquet: this.api.href(`/api/studies/${id}/results.parquet`),
      toml: this.api.href(`/api/studies/${id}/study.toml`),
    };
  }
}
