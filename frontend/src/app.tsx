/**
 * The app shell: the login gate, the header (pages the role may use, E-STOP for operators),
 * the always-visible health strip and connection banner, and the routes (one table: path,
 * lowest role, nav entry, page).
 */
import type { JSX } from "preact";
import { useEffect, useMemo } from "preact/hooks";
import { AlarmStrip } from "./alarms/AlarmStrip";
import { AlarmsPage } from "./alarms/AlarmsPage";
import { ConnectionBanner } from "./components/Banner";
import { EStop } from "./components/EStop";
import { HealthStrip } from "./components/HealthStrip";
import { LiveStore } from "./live/store";
import { useObservable } from "./observable";
import { CampaignEditorPage } from "./pages/CampaignEditor";
import { CampaignsPage } from "./pages/Campaigns";
import { ComparePage } from "./pages/Compare";
import { ConsolePage } from "./pages/Console";
import { LoginPage } from "./pages/Login";
import { RunPage } from "./pages/RunPage";
import { RunsPage } from "./pages/Runs";
import { AuditPage } from "./pages/Audit";
import { UsersPage } from "./pages/Users";
import { QueuePage } from "./queue/QueuePage";
import { QueueSummaryPage } from "./queue/QueueSummaryPage";
import { CampaignHistoryPage } from "./results/CampaignHistoryPage";
import { StudiesPage } from "./studies/StudiesPage";
import { StudyPage } from "./studies/StudyPage";
import { CalibrationNewPage } from "./fielddata/CalibrationNewPage";
import { CalibrationPage } from "./fielddata/CalibrationPage";
import { CalibrationsPage } from "./fielddata/CalibrationsPage";
import { ImportPage } from "./fielddata/ImportPage";
import { match, navigate, onLinkClick, useRoute } from "./router";
import type { Session } from "./session";
import type { Role } from "./api/types";
import { loadTheme, themeStore } from "./theme";

declare global {
  interface Window {
    __hilsLive?: LiveStore;
  }
}

/** What a page gets: the session (API, role) and the live store. */
interface PageContext {
  session: Session;
  store: LiveStore;
}

/**
 * One route: its path (`:name` segments are parameters), the lowest role that may open it
 * (others get the refusal naming `what`; the server checks the role anyway), its entry in the
 * header (`nav`, shown to the roles that may open it) and the page.
 */
interface RouteEntry {
  path: string;
  min: Role;
  what: string;
  nav?: string;
  hint?: string; // the refusal's second sentence
  page: (ctx: PageContext, params: Record<string, string>) => JSX.Element;
}

const MONITOR_HINT = "The monitor shows the live run read-only.";

/** In match order (fixed paths before the `:id` paths that would also match them). */
const ROUTES: RouteEntry[] = [
  {
    path: "/console",
    min: "operator",
    what: "The console",
    nav: "Console",
    hint: MONITOR_HINT,
    page: ({ session, store }) => <ConsolePage session={session} store={store} readOnly={false} />,
  },
  {
    path: "/monitor",
    min: "viewer",
    what: "The monitor",
    nav: "Monitor",
    page: ({ session, store }) => <ConsolePage session={session} store={store} readOnly={true} />,
  },
  { path: "/campaigns", min: "viewer", what: "Campaigns", nav: "Campaigns", page: ({ session }) => <CampaignsPage session={session} /> },
  {
    path: "/campaigns/new",
    min: "engineer",
    what: "Creating campaigns",
    hint: MONITOR_HINT,
    page: ({ session }) => <CampaignEditorPage session={session} id={null} />,
  },
  {
    path: "/campaigns/:id",
    min: "viewer",
    what: "Campaigns",
    page: ({ session }, p) => <CampaignEditorPage session={session} id={Number(p.id)} />,
  },
  {
    path: "/campaigns/:id/history",
    min: "viewer",
    what: "Campaign history",
    page: ({ session }, p) => <CampaignHistoryPage session={session} id={Number(p.id)} />,
  },
  {
    path: "/studies",
    min: "viewer",
    what: "Studies",
    nav: "Studies",
    page: ({ session, store }) => <StudiesPage session={session} store={store} />,
  },
  {
    path: "/studies/new",
    min: "engineer",
    what: "Creating studies",
    page: ({ session, store }) => <StudyPage session={session} store={store} id={null} />,
  },
  {
    path: "/studies/:id",
    min: "viewer",
    what: "Studies",
    page: ({ session, store }, p) => <StudyPage session={session} store={store} id={Number(p.id)} />,
  },
  {
    path: "/cycles/import",
    min: "engineer",
    what: "Importing measured logs",
    nav: "Import log",
    page: ({ session }) => <ImportPage session={session} />,
  },
  {
    path: "/calibrations",
    min: "viewer",
    what: "Calibrations",
    nav: "Calibrations",
    page: ({ session }) => <CalibrationsPage session={session} />,
  },
  {
    path: "/calibrations/new",
    min: "engineer",
    what: "Calibrating",
    page: ({ session }) => <CalibrationNewPage session={session} />,
  },
  {
    path: "/calibrations/:id",
    min: "viewer",
    what: "Calibrations",
    page: ({ session }, p) => <CalibrationPage session={session} id={Number(p.id)} />,
  },
  { path: "/runs", min: "viewer", what: "Runs", nav: "Runs", page: ({ session }) => <RunsPage session={session} /> },
  { path: "/compare", min: "viewer", what: "Comparing runs", nav: "Compare", page: ({ session }) => <ComparePage session={session} /> },
  {
    path: "/runs/:id",
    min: "viewer",
    what: "Runs",
    page: ({ session, store }, p) => <RunPage session={session} runId={p.id!} store={store} />,
  },
  { path: "/queue", min: "viewer", what: "The bench queue", nav: "Queue", page: ({ session, store }) => <QueuePage session={session} store={store} /> },
  {
    path: "/queue/summary",
    min: "viewer",
    what: "The bench queue",
    page: ({ session, store }) => <QueueSummaryPage session={session} store={store} />,
  },
  { path: "/alarms", min: "viewer", what: "Alarms", nav: "Alarms", page: ({ session, store }) => <AlarmsPage session={session} store={store} /> },
  { path: "/users", min: "admin", what: "User administration", nav: "Users", page: ({ session }) => <UsersPage session={session} /> },
  { path: "/audit", min: "admin", what: "The audit log", nav: "Audit", page: ({ session }) => <AuditPage session={session} /> },
];

const NAV = ROUTES.filter((r): r is RouteEntry & { nav: string } => r.nav !== undefined);

export function homeFor(role: Role | undefined): string {
  if (role === "operator" || role === "admin") return "/console";
  if (role === "engineer") return "/campaigns";
  return "/monitor";
}

export function App({ session }: { session: Session }) {
  useObservable(session);
  const route = useRoute();
  const store = useMemo(() => (session.user ? new LiveStore(session.api, () => session.lost()) : null), [session.user?.id]);

  useEffect(() => {
    void session.load();
  }, [session]);

  const userId = session.user?.id;
  useEffect(() => {
    themeStore.set(userId === undefined ? "light" : loadTheme(userId)); // each user's own choice
  }, [userId]);

  useEffect(() => {
    store?.start();
    if (store) window.__hilsLive = store; // for the browser tests and the benchmark
    return () => store?.stop();
  }, [store]);

  if (!session.checked) return <p class="loading">Loading…</p>;

  if (!session.user || !store) {
    if (route.path !== "/login") {
      const next = route.path + window.location.search;
      return <Redirect to={`/login${next && next !== "/" ? `?next=${encodeURIComponent(next)}` : ""}`} />;
    }
    return (
      <LoginPage
        session={session}
        onDone={() => {
          const to = route.params.get("next");
          navigate(to && to.startsWith("/") && to !== "/login" ? to : homeFor(session.role()), true);
        }}
      />
    );
  }

  const user = session.user;
  if (route.path === "/" || route.path === "/login") return <Redirect to={homeFor(user.role)} />;

  return (
    <div class="shell">
      <header class="top">
        <a class="brand" href={homeFor(user.role)} onClick={onLinkClick}>
          HILS console
        </a>
        <nav aria-label="Pages">
          {NAV.filter((n) => session.can(n.min)).map((n) => (
            <a
              key={n.path}
              href={n.path}
              onClick={onLinkClick}
              aria-current={route.path.startsWith(n.path) ? "page" : undefined}
            >
              {n.nav}
            </a>
          ))}
        </nav>
        <span class="spacer" />
        <ThemeToggle userId={user.id} />
        <span class="user" data-testid="user">
          {user.username} <span class="role">({user.role})</span>
        </span>
        <button
          type="button"
          class="small"
          onClick={async () => {
            await session.logout();
            navigate("/login");
          }}
        >
          Log out
        </button>
        {session.can("operator") ? <EStop api={session.api} /> : null}
      </header>
      <HealthStrip store={store} canAck={session.can("operator")} />
      <AlarmStrip store={store} api={session.api} canAck={session.can("operator")} />
      <ConnectionBanner session={session} store={store} />
      <Page path={route.path} session={session} store={store} />
    </div>
  );
}

function ThemeToggle({ userId }: { userId: number }) {
  useObservable(themeStore);
  const dark = themeStore.theme === "dark";
  return (
    <button
      type="button"
      class="small"
      data-testid="theme-toggle"
      aria-pressed={dark}
      title="Dark theme for lab screens (kept for your user on this computer)"
      onClick={() => themeStore.set(dark ? "light" : "dark", userId)}
    >
      {dark ? "Light theme" : "Dark theme"}
    </button>
  );
}

function Page({ path, session, store }: { path: string; session: Session; store: LiveStore }) {
  for (const r of ROUTES) {
    const params = match(r.path, path);
    if (!params) continue;
    if (!session.can(r.min)) return <Refused what={r.what} role={r.min} hint={r.hint} />;
    return r.page({ session, store }, params);
  }
  return (
    <main class="page">
      <h1>Not found</h1>
      <p>
        No page at {path}. <a href="/" onClick={onLinkClick}>Home</a>
      </p>
    </main>
  );
}

function Redirect({ to }: { to: string }) {
  useEffect(() => navigate(to, true), [to]);
  return null;
}

function Refused({ what, role, hint }: { what: string; role: Role; hint?: string | undefined }) {
  return (
    <main class="page">
      <h1>Not for your role</h1>
      <p class="error forbidden" role="alert" data-testid="refused">
        {what} needs the {role} role{role === "admin" ? "" : " or above"}.{hint ? ` ${hint}` : ""}
      </p>
    </main>
  );
}
