"""The 3D scene: its status, and replaying a recorded run at a time (viewer and above).

``GET /api/scene/status``: whether the viser server runs, its mode (idle, live, replay), the
pose shown, connected 3D viewers. ``POST /api/scene/replay`` ``{"run_id", "t_s"}``: put the
machine where it was at ``t_s`` of that run (clipped to the trace; the first call for a run
also draws its tooth-tip path). The frontend's time cursor drives it. The scene is shared by
every viewer, so during a live run replay is refused with 409. It changes only what the 3D view
shows (nothing stored), so it is not written to the audit log.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, Request, status
from pydantic import BaseModel, Field

from hils.app.core.db import SessionDep
from hils.app.core.deps import ViewerUser
from hils.app.core.errors import FieldError
from hils.app.core.tables import Run
from hils.app.scene.scene import SceneBusy, SceneNotRunning, SceneService
from hils.app.scene.scene_replay import TraceUnusable
from hils.physics.errors import ModelFileError

router = APIRouter(prefix="/api/scene", tags=["scene"])
RUN_ID_PATTERN = r"^[A-Za-z0-9_.-]+$"
MAX_TIME_S = 1.0e7


class ScenePose(BaseModel):
    swing_angle_rad: float
    boom_stroke_m: float
    arm_stroke_m: float
    bucket_stroke_m: float


class SceneReplayRequest(BaseModel):
    run_id: str = Field(min_length=1, max_length=64, pattern=RUN_ID_PATTERN)
    t_s: float = Field(ge=-MAX_TIME_S, le=MAX_TIME_S, allow_inf_nan=False, description="[s]")


class SceneReplayPublic(BaseModel):
    run_id: str
    t_s: float = Field(description="time shown [s] (the request's, clipped to the trace)")
    t_start_s: float
    t_end_s: float
    rows: int
    missing_signals: list[str] = Field(description="pose signals the trace lacks (initial pose)")
    machine: str | None
    pose: ScenePose


class SceneReplayState(BaseModel):
    run_id: str | None
    t_s: float | None
    t_start_s: float
    t_end_s: float


class SceneStatusPublic(BaseModel):
    running: bool
    port: int = Field(description="viser's port on 127.0.0.1 (reach it through /viser only)")
    viser_version: str
    machine: str
    mode: str = Field(description="idle, live (a run drives it) or replay")
    live: bool
    clients: int = Field(description="connected 3D viewers")
    pose_rate_hz: float
    updates_received: int
    poses_sent: int
    pose: ScenePose | None
    replay: SceneReplayState | None


def get_scene(request: Request) -> SceneService:
    scene = getattr(request.app.state, "scene", None)
    if scene is None or not scene.running:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "the 3D scene is not running")
    return scene


UNAVAILABLE: dict[int | str, dict[str, Any]] = {503: {"description": "the 3D scene is not running"}}


@router.get("/status", response_model=SceneStatusPublic, responses=UNAVAILABLE)
def scene_status(request: Request, _user: ViewerUser) -> SceneStatusPublic:
    scene = get_scene(request)
    s: dict[str, Any] = scene.status()
    replay = s.pop("replay")
    return SceneStatusPublic(
        **{k: v for k, v in s.items() if k != "pose"},
        pose=ScenePose(**s["pose"]) if s["pose"] else None,
        replay=SceneReplayState(**replay) if replay else None,
    )


@router.post(
    "/replay",
    response_model=SceneReplayPublic,
    responses={
        404: {"description": "no such run"},
        409: {"description": "a live run drives the scene, or the run has no usable trace"},
        **UNAVAILABLE,
    },
)
def scene_replay(
    request: Request,
    body: SceneReplayRequest,
    db: SessionDep,
    _user: ViewerUser,
) -> SceneReplayPublic:
    scene = get_scene(request)
    run = db.get(Run, body.run_id)
    if run is None:
        raise FieldError("run_id", "no such run", status_code=404)
    try:
        r = scene.replay(Path(run.run_dir), body.t_s, run_id=run.id)
    except SceneBusy as exc:
        raise FieldError("run_id", f"{exc}; replay after it ends", status_code=409) from exc
    except (TraceUnusable, ModelFileError) as exc:
        raise FieldError("run_id", f"cannot replay this run: {exc}", status_code=409) from exc
    except SceneNotRunning as exc:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, str(exc)) from exc
    return SceneReplayPublic(
        run_id=run.id,
        t_s=r["t_s"],
        t_start_s=r["t_start_s"],
        t_end_s=r["t_end_s"],
        rows=r["rows"],
        missing_signals=r["missing_signals"],
        machine=r["machine"],
        pose=ScenePose(**r["pose"]),
    )
