/**
 * The console's live plots: which signals, fixed ranges, and limit lines from the campaign.
 * Colours are the Okabe–Ito palette (told apart with every common colour-vision deficiency),
 * named as CSS variables so the dark theme can lighten them: a target or command is always
 * orange and dashed, a measured value always blue and solid.
 */
import type { LimitLine, PlotSpec } from "./chart";

const MPA = 1e-6;

export const CONSOLE_PLOTS: PlotSpec[] = [
  {
    id: "speed",
    title: "Motor speed",
    unit: "rad/s",
    yRange: [-250, 250],
    series: [
      { key: "speed_request_rad_per_s", label: "target", color: "--c-target", dash: [7, 4], width: 2 },
      { key: "speed_measured_rad_per_s", label: "measured", color: "--c-measured", width: 2 },
    ],
  },
  {
    id: "torque",
    title: "Load torque",
    unit: "N m",
    yRange: [-850, 850],
    series: [
      { key: "torque_command_Nm", label: "commanded", color: "--c-target", dash: [7, 4], width: 2 },
      { key: "torque_measured_Nm", label: "measured", color: "--c-measured", width: 2 },
    ],
  },
  {
    id: "strokes",
    title: "Cylinder strokes",
    unit: "m",
    yRange: [0, 1.6],
    series: [
      { key: "boom_stroke_m", label: "boom", color: "--c-green" },
      { key: "arm_stroke_m", label: "arm", color: "--c-purple" },
      { key: "bucket_stroke_m", label: "bucket", color: "--c-sky" },
    ],
  },
  {
    id: "pressures",
    title: "Pressures",
    unit: "MPa",
    yRange: [-2, 36],
    series: [
      { key: "pump1_pressure_Pa", label: "pump 1", color: "--c-vermillion", scale: MPA },
      { key: "pump2_pressure_Pa", label: "pump 2", color: "--c-sky", scale: MPA },
      { key: "boom_head_pressure_Pa", label: "boom head", color: "--c-green", scale: MPA },
      { key: "arm_head_pressure_Pa", label: "arm head", color: "--c-purple", scale: MPA },
    ],
  },
];

/** Defaults of hils.realtime.safety_config, used when the campaign leaves a limit out. */
const DEFAULT_LIMITS = {
  motor_speed: { warn_rad_per_s: 215, trip_rad_per_s: 225 },
  shaft_torque: { warn_Nm: 620, trip_Nm: 720 },
  torque_command: { warn_Nm: 620, trip_Nm: 740 },
};

function num(x: unknown): number | null {
  return typeof x === "number" && Number.isFinite(x) ? x : null;
}

function level(limits: Record<string, unknown> | null, name: keyof typeof DEFAULT_LIMITS, key: string): number {
  const section = limits?.[name] as Record<string, unknown> | undefined;
  const v = num(section?.[key]);
  const d = (DEFAULT_LIMITS[name] as Record<string, number>)[key]!;
  return v ?? d;
}

function pair(value: number, lv: LimitLine["level"], label: string, align?: LimitLine["align"]): LimitLine[] {
  const a = align ? { align } : {};
  return [
    { value, level: lv, label: `${label} +${value}`, ...a },
    { value: -value, level: lv, label: `${label} −${value}`, ...a },
  ];
}

type LimitName = keyof typeof DEFAULT_LIMITS;

/** ±warn and ±trip of one limit (labels: `<prefix>warn +620`). */
function levels(limits: Record<string, unknown> | null, name: LimitName, prefix = "", align?: LimitLine["align"]): LimitLine[] {
  const unit = name === "motor_speed" ? "rad_per_s" : "Nm";
  return [
    ...pair(level(limits, name, `warn_${unit}`), "warn", `${prefix}warn`, align),
    ...pair(level(limits, name, `trip_${unit}`), "trip", `${prefix}trip`, align),
  ];
}

/** Limit lines per plot id for a campaign's `[limits]` (missing keys: the defaults). The torque
 * plot shows the shaft torque's levels and, where they differ, the torque command's. */
export function limitLines(limits: Record<string, unknown> | null): Record<string, LimitLine[]> {
  return {
    speed: levels(limits, "motor_speed"),
    torque: [...levels(limits, "shaft_torque"), ...commandLevels(limits)],
  };
}

function commandLevels(limits: Record<string, unknown> | null): LimitLine[] {
  const shaft = new Set(levels(limits, "shaft_torque").map((l) => l.value));
  return levels(limits, "torque_command", "cmd ", "center").filter((l) => !shaft.has(l.value));
}

/** Which limit a recorded signal is held to (the supervisor's conditions). */
const SIGNAL_LIMIT: Record<string, LimitName> = {
  motor_speed_rad_per_s: "motor_speed",
  speed_measured_rad_per_s: "motor_speed",
  shaft_torque_Nm: "shaft_torque",
  torque_measured_Nm: "shaft_torque",
  torque_command_Nm: "torque_command",
};

/** Limit lines for a plot of recorded signals (a run's page): the levels of the limits its
 * signals are held to, from the run's campaign `[limits]` (the one limit spec). */
export function limitLinesFor(keys: readonly string[], limits: Record<string, unknown> | null): LimitLine[] {
  const names = new Set(keys.map((k) => SIGNAL_LIMIT[k]).filter((n): n is LimitName => n !== undefined));
  if (names.has("torque_command") && names.has("shaft_torque")) {
    return [...levels(limits, "shaft_torque"), ...commandLevels(limits), ...(names.has("motor_speed") ? levels(limits, "motor_speed") : [])];
  }
  return [...names].flatMap((n) => levels(limits, n));
}
