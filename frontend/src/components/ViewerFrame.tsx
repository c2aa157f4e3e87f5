/**
 * The 3D view: viser's own client in an iframe (same origin, behind the same login). The
 * server configures viser for the console (hils.app.scene.scene: no developer panel, no logo, a
 * camera that frames the machine); "Reset view" reloads the client, which puts the camera back
 * on that preset for this viewer only (the scene is shared: other viewers keep their view).
 * The client follows the page's theme (viser's `darkMode` URL flag).
 */
import { useState } from "preact/hooks";
import { useObservable } from "../observable";
import { themeStore } from "../theme";

const KEY = "hils.3d";
const DPR_KEY = "hils.3d.dpr"; // a fixed device pixel ratio for viser (e.g. 0.5: a quarter of the pixels)

export function viserUrl(dark: boolean, dprSetting: string | null): string {
  const q = new URLSearchParams();
  const dpr = Number(dprSetting);
  if (dpr > 0 && dpr <= 4) q.set("fixedDpr", String(dpr));
  if (dark) q.set("darkMode", "");
  const qs = q.toString();
  return qs ? `/viser/?${qs}` : "/viser/";
}

export function ViewerFrame({ title = "3D view" }: { title?: string }) {
  const [on, setOn] = useState(() => localStorage.getItem(KEY) !== "off");
  const [generation, setGeneration] = useState(0);
  const dark = useObservable(themeStore).theme === "dark";
  const toggle = () => {
    localStorage.setItem(KEY, on ? "off" : "on");
    setOn(!on);
  };
  return (
    <section class="viewer" aria-label={title}>
      <div class="viewer-bar">
        <h2>{title}</h2>
        <span class="viewer-buttons">
          {on ? (
            <button
              type="button"
              class="small"
              data-testid="reset-view"
              onClick={() => setGeneration((g) => g + 1)}
              title="Put the camera back on the view of the whole machine"
            >
              Reset view
            </button>
          ) : null}
          <button type="button" class="small" onClick={toggle} aria-pressed={on}>
            {on ? "Hide 3D" : "Show 3D"}
          </button>
        </span>
      </div>
      {on ? (
        <iframe
          key={`${generation}-${dark}`}
          src={viserUrl(dark, localStorage.getItem(DPR_KEY))}
          title="3D view of the excavator (viser)"
          data-testid="viser-frame"
        />
      ) : (
        <p class="hint">3D view hidden (saves CPU on slow machines).</p>
      )}
    </section>
  );
}
