"""The result codec (:mod:`pcaimit_flows.result_codec`) as a Prefect result serializer."""

from __future__ import annotations

from typing import Any

from prefect.serializers import Serializer
from pydantic import Field

from .result_codec import decode, encode

__all__ = ["ProjectSerializer"]


class ProjectSerializer(Serializer):
    """:func:`~pcaimit_flows.result_codec.encode` and
    :func:`~pcaimit_flows.result_codec.decode` as a Prefect result serializer
    (``"pcaimit"``)."""

    type: str = Field(default="pcaimit", frozen=True)

    def dumps(self, obj: Any) -> bytes:
        """The result as the codec's JSON document."""
        return encode(obj)

    def loads(self, blob: bytes) -> Any:
        """The result of a document written by :meth:`dumps`."""
        return decode(blob)
