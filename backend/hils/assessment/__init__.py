"""Assessments of a test run and its reports: parse, judge on the trace and events, render.

Above ``realtime`` (it reads run directories and campaigns), below ``app`` and ``cli``; see
docs/test-sequences.md.
"""
