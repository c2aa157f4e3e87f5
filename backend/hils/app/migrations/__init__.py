"""Alembic migrations of the console database (run by ``hils.app.db.run_migrations``)."""
