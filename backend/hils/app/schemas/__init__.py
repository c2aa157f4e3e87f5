"""Request and response models (pydantic v2), one module per resource.

Families: ``<Thing>Create`` (POST body), ``<Thing>Update`` (PATCH/PUT body), ``<Thing>Public``
(what the API returns; never a password hash or a token hash).
"""
