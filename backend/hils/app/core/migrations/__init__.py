"""Alembic migrations of the console database (run by ``hils.app.core.db.run_migrations``)."""
