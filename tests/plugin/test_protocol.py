"""The request attachment as the service reads it: JSON, one value per key, checked by the request schema."""
from __future__ import annotations

import pytest

from stiffmill.plugin.protocol import ServiceError, parse_meta


def _refused(attachment: bytes) -> str:
    with pytest.raises(ServiceError) as exc:
        parse_meta(attachment, "fallback")
    assert exc.value.code == "BAD_REQUEST"
    return exc.value.message


def test_a_key_given_twice_is_refused_not_kept_last():
    assert parse_meta(b'{"request_id": "r1", "options": {"seed": 3}}', "fallback").request_id == "r1"
    assert _refused(b'{"request_id": "r1", "options": {"seed": 3, "seed": 4}}') == (
        "attachment: the key 'seed' is given twice in one object")


def test_what_is_no_json_number_or_no_json_is_said_so():
    assert _refused(b'{"options": {"timeout_s": NaN}}') == "the attachment is not JSON: NaN is not a JSON number"
    assert _refused(b'{"options": ').startswith("the attachment is not JSON: Expecting value")
    assert _refused(b'{"options": {"timeout_s": 0}}').startswith("attachment options/timeout_s: 0")
