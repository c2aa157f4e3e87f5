"""First start: the ``admin`` account and the demo campaigns.

The admin password is ``HILS_ADMIN_PASSWORD`` (``Settings.admin_password``) or, when unset,
generated and printed once to stdout; it is never written anywhere else. Demo campaigns are
the ``models/campaigns/*.toml`` files, seeded only when the database holds no campaign at all;
demo studies the ``models/studies/*.toml`` files, seeded only when it holds no study.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from sqlalchemy.orm import Session

from hils.app.core import audit, user_store
from hils.app.core.security import generate_password, hash_password
from hils.app.core.settings import Settings
from hils.app.core.tables import User
from hils.app.runs import campaign_store
from hils.realtime.campaign import CampaignError, check_campaign, load_campaign, parse_campaign

ADMIN_USERNAME = "admin"
log = logging.getLogger("hils.app")


def seed_admin(db: Session, settings: Settings) -> str | None:
    """Create ``admin`` if no admin exists; returns the generated password (None if given)."""
    if user_store.any_admin(db):
        return None
    given = settings.admin_password.get_secret_value() if settings.admin_password else ""
    password = given or generate_password()
    existing = user_store.by_name(db, ADMIN_USERNAME)
    if existing is not None:  # an 'admin' demoted to another role: restore it
        existing.role, existing.active = "admin", True
        existing.password_hash = hash_password(password)
    else:
        admin = User(username=ADMIN_USERNAME, password_hash=hash_password(password), role="admin")
        user_store.add(db, admin)
    audit.record(db, None, "user.seed_admin", f"user:{ADMIN_USERNAME}", {})
    db.commit()
    return None if given else password


def seed_campaigns(db: Session, models_dir: Path) -> list[str]:
    """Insert the demo campaign files if there is no campaign yet; returns the names added."""
    if campaign_store.any_campaign(db):
        return []
    added = []
    for path in sorted((models_dir / "campaigns").glob("*.toml")):
        try:
            c = load_campaign(path)
            check_campaign(c, models_dir)
        except CampaignError as exc:
            log.warning("demo campaign %s skipped: %s", path.name, exc)
            continue
        campaign_store.add(db, c, created_by=None)
        audit.record(db, None, "campaign.seed", f"campaign:{c.name}", {"file": path.name})
        added.append(c.name)
    db.commit()
    return added


def seed_studies(db: Session, models_dir: Path) -> list[str]:
    """Insert the demo study files (``models/studies/*.toml``) if there is no study yet, each
    checked against its campaign (a live one of the console); returns the names added."""
    import tomllib

    from hils.app.studies import study_store
    from hils.studies.results_store import design_fingerprint
    from hils.studies.study_check import check_study
    from hils.studies.study_spec import parse_study

    if study_store.any_study(db):
        return []
    added = []
    for path in sorted((models_dir / "studies").glob("*.toml")):
        try:
            s = parse_study(tomllib.loads(path.read_text()))
            row = study_store.live_campaign(db, s.campaign)
            if row is None:
                raise CampaignError("study.campaign", f"no campaign {s.campaign!r}")
            check_study(s, parse_campaign(row.document), models_dir)
            if study_store.name_taken(db, s.name):
                raise CampaignError("study.name", f"a study {s.name!r} exists")
        except (CampaignError, OSError, ValueError) as exc:
            log.warning("demo study %s skipped: %s", path.name, exc)
            continue
        study_store.add(db, s, None, design_fingerprint(s))
        audit.record(db, None, "study.seed", f"study:{s.name}", {"file": path.name})
        added.append(s.name)
    db.commit()
    return added


def seed(db: Session, settings: Settings) -> None:
    password = seed_admin(db, settings)
    if password is not None:
        # printed once, to stdout only (not to the log): the operator copies it from the console
        print(
            f"hils: created user '{ADMIN_USERNAME}' with password: {password}\n"
            "hils: set HILS_ADMIN_PASSWORD to choose it; change it under Users.",
            file=sys.stdout,
            flush=True,
        )
    if settings.seed_demo_campaigns:
        seed_campaigns(db, settings.models_dir)
        seed_studies(db, settings.models_dir)
