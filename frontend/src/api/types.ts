/** Names for the generated schema types the pages use (aliases only: nothing hand-typed). */
import type { components } from "./schema";

type S = components["schemas"];
export type UserPublic = S["UserPublic"];
export type UserAdminView = S["UserAdminView"];
export type AuditEntryPublic = S["AuditEntryPublic"];
export type TokenPublic = S["TokenPublic"];
export type HealthPublic = S["HealthPublic"];
export type MachineSummary = S["MachineSummary"];
export type MachineDetail = S["MachineDetail"];
export type MachineParameter = S["MachineParameter"];
export type CycleSummary = S["CycleSummary"];
export type CycleDetail = S["CycleDetail"];
export type CyclePreview = S["CyclePreview"];
export type BenchPublic = S["BenchPublic"];
export type CampaignPublic = S["CampaignPublic"];
export type CampaignDocument = S["CampaignDocument"];
export type CampaignVersionPublic = S["CampaignVersionPublic"];
export type CampaignVersionDocument = S["CampaignVersionDocument"];
export type RunPublic = S["RunPublic"];
export type RunDetail = S["RunDetail"];
export type RunLive = S["RunLive"];
export type RunEventPublic = S["RunEventPublic"];
export type AlarmPublic = S["AlarmPublic"];
export type AlarmsAcknowledged = S["AlarmsAcknowledged"];
export type TracePublic = S["TracePublic"];
export type SignalsPublic = S["SignalsPublic"];
export type ComparePublic = S["ComparePublic"];
export type SignalDifferencePublic = S["SignalDifferencePublic"];
export type SceneReplayPublic = S["SceneReplayPublic"];
export type SceneStatusPublic = S["SceneStatusPublic"];
export type Role = UserPublic["role"];
export type QueuePublic = S["QueuePublic"];
export type QueueItemPublic = S["QueueItemPublic"];
export type QueueItemCreate = S["QueueItemCreate"];
export type QueueSummary = S["QueueSummary"];
export type QueueSummaryRun = S["QueueSummaryRun"];
// Studies (routes/studies.py, schemas/studies.py). The study document itself is `dict[str, Any]`
// in the server's schema (parse_study checks it), so it is `{[key: string]: unknown}` here: the
// form reads it field by field (studies/studyDocument.ts) instead of trusting a shape.
export type StudyPublic = S["StudyPublic"];
export type StudyState = StudyPublic["state"];
export type StudyProgress = S["StudyProgress"];
export type StudyDocumentBody = S["StudyDocument"]["document"];
export type StudyVersion = S["StudyVersionPublic"];
export type StudyParameterInfo = S["StudyParameterPublic"];
export type ResultColumn = S["ResultColumn"];
export type ResultColumnKind = ResultColumn["kind"];
export type StudyResults = S["StudyResults"];
export type ResultRow = StudyResults["rows"][number];
export type StudyPoint = S["StudyPointPublic"];
export type StudySensitivity = S["StudySensitivity"];
export type SensitivityEntry = StudySensitivity["outputs"][string][number];
export type LiveStudy = S["LiveStudy"];
