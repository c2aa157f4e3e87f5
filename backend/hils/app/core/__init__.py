"""The server's core: settings, database and tables, users and sessions, roles and their
dependencies, errors, audit, the first admin and the request guards (origin, body size,
security headers, login throttle).
"""
