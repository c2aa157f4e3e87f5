"""Login and the session token."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .users import MAX_PASSWORD_LENGTH, Username, UserPublic


class LoginRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    username: Username
    password: str = Field(min_length=1, max_length=MAX_PASSWORD_LENGTH)


class TokenPublic(BaseModel):
    """The bearer token (also set as the HttpOnly cookie ``hils_token``)."""

    access_token: str
    token_type: Literal["bearer"] = "bearer"
    expires_at: datetime
    user: UserPublic
