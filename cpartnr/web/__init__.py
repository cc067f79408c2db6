"""A person plays one agent in a web page: the ``browser`` agent, its server and studies.

Needs the ``web`` extra (Starlette, uvicorn, websockets); nothing else in cpartnr imports
this package, so ``make run`` works without it. docs/people.md describes it.
"""
