/** The 3D view: viser's own client in an iframe (same origin, behind the same login). */
import { useState } from "preact/hooks";

const KEY = "hils.3d";
const DPR_KEY = "hils.3d.dpr"; // a fixed device pixel ratio for viser (e.g. 0.5: a quarter of the pixels)

function viserUrl(): string {
  const dpr = Number(localStorage.getItem(DPR_KEY));
  return dpr > 0 && dpr <= 4 ? `/viser/?fixedDpr=${dpr}` : "/viser/";
}

export function ViewerFrame({ title = "3D view" }: { title?: string }) {
  const [on, setOn] = useState(() => localStorage.getItem(KEY) !== "off");
  const toggle = () => {
    localStorage.setItem(KEY, on ? "off" : "on");
    setOn(!on);
  };
  return (
    <section class="viewer" aria-label={title}>
      <div class="viewer-bar">
        <h2>{title}</h2>
        <button type="button" class="small" onClick={toggle} aria-pressed={on}>
          {on ? "Hide 3D" : "Show 3D"}
        </button>
      </div>
      {on ? (
        <iframe src={viserUrl()} title="3D view of the excavator (viser)" data-testid="viser-frame" />
      ) : (
        <p class="hint">3D view hidden (saves CPU on slow machines).</p>
      )}
    </section>
  );
}
