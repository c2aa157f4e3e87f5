import { ApiError } from "../api/errors";

/** A failed action's message (role refusals, conflicts, validation) where it happened. */
export function ErrorText({ error }: { error: unknown }) {
  if (!error) return null;
  const text = error instanceof ApiError ? error.message : error instanceof Error ? error.message : String(error);
  const kind = error instanceof ApiError ? error.kind : "other";
  return (
    <p class={`error ${kind}`} role="alert" data-error-kind={kind}>
      {text}
    </p>
  );
}
