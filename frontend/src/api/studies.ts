/**
 * The calls of the Studies page (routes/studies.py) through the typed client: every path,
 * parameter, body and answer type is the generated schema's (schema.d.ts, `npm run gen:api`);
 * the names the page uses for them are aliases in types.ts.
 */
import type { ApiClient } from "./client";
import type { operations } from "./schema";
import type {
  CampaignPublic,
  StudyDocumentBody,
  StudyParameterInfo,
  StudyPoint,
  StudyPublic,
  StudyResults,
  StudySensitivity,
  StudyVersion,
} from "./types";

/** Sort, order and paging of GET /api/studies/{study_id}/results. */
export type ResultsQuery = NonNullable<operations["study_results_api_studies__study_id__results_get"]["parameters"]["query"]>;

export class StudiesApi {
  constructor(private readonly api: ApiClient) {}

  list(): Promise<StudyPublic[]> {
    return this.api.get("/api/studies");
  }
  get(id: number): Promise<StudyPublic> {
    return this.api.get("/api/studies/{study_id}", { path: { study_id: id } });
  }
  create(document: StudyDocumentBody): Promise<StudyPublic> {
    return this.api.post("/api/studies", { body: { document } });
  }
  update(id: number, document: StudyDocumentBody, expected_version: number): Promise<StudyPublic> {
    return this.api.put("/api/studies/{study_id}", { path: { study_id: id }, body: { document, expected_version } });
  }
  async remove(id: number): Promise<void> {
    await this.api.delete("/api/studies/{study_id}", { path: { study_id: id } });
  }
  versions(id: number): Promise<StudyVersion[]> {
    return this.api.get("/api/studies/{study_id}/versions", { path: { study_id: id } });
  }
  parameters(campaign: string): Promise<StudyParameterInfo[]> {
    return this.api.get("/api/study-parameters", { query: { campaign } });
  }
  run(id: number, fresh: boolean): Promise<StudyPublic> {
    return this.api.post("/api/studies/{study_id}/run", { path: { study_id: id }, body: { fresh } });
  }
  cancel(id: number): Promise<StudyPublic> {
    return this.api.post("/api/studies/{study_id}/cancel", { path: { study_id: id } });
  }
  results(id: number, query: ResultsQuery = {}, signal?: AbortSignal): Promise<StudyResults> {
    return this.api.get("/api/studies/{study_id}/results", { path: { study_id: id }, query, ...(signal ? { signal } : {}) });
  }
  point(id: number, index: number): Promise<StudyPoint> {
    return this.api.get("/api/studies/{study_id}/points/{index}", { path: { study_id: id, index } });
  }
  campaignFromPoint(id: number, index: number, name: string, description = ""): Promise<CampaignPublic> {
    return this.api.post("/api/studies/{study_id}/points/{index}/campaign", {
      path: { study_id: id, index },
      body: { name, description },
    });
  }
  sensitivity(id: number): Promise<StudySensitivity> {
    return this.api.get("/api/studies/{study_id}/sensitivity", { path: { study_id: id } });
  }
  /** Download links (the browser sends the cookie). */
  links(id: number): { csv: string; parquet: string; toml: string } {
    const path = { study_id: id };
    return {
      csv: this.api.url("/api/studies/{study_id}/results.csv", { path }),
      parquet: this.api.url("/api/studies/{study_id}/results.parquet", { path }),
      toml: this.api.url("/api/studies/{study_id}/study.toml", { path }),
    };
  }
}
