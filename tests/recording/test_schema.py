"""The format declaration: servo-unit conversions, metadata records, JSON schemas, docs coverage."""

from __future__ import annotations

from pathlib import Path

import jsonschema
import numpy as np
import pytest

from motiontrans.recording import ChArUcoBoard, SessionMeta
from motiontrans.recording import schema as S

from .factories import BOARD, human_meta

DOC = Path(__file__).resolve().parents[2] / "docs" / "recording-format.md"


def test_servo_endpoints_exact() -> None:
    zero = S.inspire_servo_to_rad(np.zeros(6))
    full = S.inspire_servo_to_rad(np.full(6, 1000.0))
    assert zero.tolist() == [1.6467, 1.6467, 1.6467, 1.6467, 0.4712, 1.4990]
    assert full.tolist() == [0.3377, 0.3377, 0.3377, 0.3377, 0.0, 0.3367]
    assert S.inspire_rad_to_servo(zero).tolist() == [0.0] * 6
    assert S.inspire_rad_to_servo(full).tolist() == [1000.0] * 6


def test_servo_round_trip_every_integer_unit() -> None:
    units = np.repeat(np.arange(1001, dtype=np.float64)[:, None], 6, axis=1)
    rad = S.inspire_servo_to_rad(units)
    back = S.inspire_rad_to_servo(rad, round_to_int=True)
    assert np.array_equal(back, units)
    np.testing.assert_allclose(S.inspire_rad_to_servo(rad), units, rtol=0, atol=1e-9)
    # and radians -> servo -> radians
    rng = np.random.default_rng(0)
    q = rng.uniform(S.INSPIRE_RAD_AT_SERVO_MAX, S.INSPIRE_RAD_AT_SERVO_ZERO, size=(50, 6))
    np.testing.assert_allclose(S.inspire_servo_to_rad(S.inspire_rad_to_servo(q)), q, rtol=0, atol=1e-12)
    # monotonic: more servo units = more open = smaller finger angle
    assert np.all(np.diff(rad, axis=0) < 0)


def test_servo_clip_and_shape() -> None:
    assert S.inspire_rad_to_servo([2.0, 0, 0, 0, -1.0, 0], clip=True)[[0, 4]].tolist() == [0.0, 1000.0]
    with pytest.raises(ValueError):
        S.inspire_servo_to_rad([1, 2, 3])


def test_meta_record_round_trip() -> None:
    meta = human_meta()
    record = meta.to_record()
    assert record["format_version"] == "1"
    assert list(record) == sorted(record)
    assert all(isinstance(v, str) for v in record.values())
    assert SessionMeta.from_record(record) == meta
    assert meta.problems() == []


def test_board_record_round_trip() -> None:
    assert ChArUcoBoard.from_record(BOARD.to_record()) == BOARD
    with pytest.raises(ValueError, match="squares_y"):
        ChArUcoBoard.from_record({"dictionary": "DICT_4X4_50", "squares_x": "5"})


def test_json_schemas_are_valid_draft_2020_12() -> None:
    for name, schema in S.JSON_SCHEMAS.items():
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["title"] == name


def test_topic_table_consistent() -> None:
    assert len(S.OPENXR_HAND_JOINTS) == 26 and S.OPENXR_HAND_JOINTS[1] == "wrist"
    assert S.OPENXR_HAND_JOINTS[25] == "little_tip"
    for spec in S.TOPICS:
        assert set(spec.required_for) <= set(spec.kinds)
        assert spec.schema_name in S.FOXGLOVE_SCHEMAS or spec.schema_name in S.JSON_SCHEMAS


def test_doc_covers_the_format() -> None:
    doc = DOC.read_text()
    for spec in S.TOPICS:
        assert f"`{spec.topic}`" in doc, spec.topic
        assert spec.schema_name in doc
    for key in (*S.SESSION_KEY_DOCS, *S.BOARD_KEY_DOCS):
        assert f"`{key}`" in doc, key
    for frame in S.FRAMES:
        assert f"`{frame}`" in doc, frame
    for joint in (*S.OPENXR_HAND_JOINTS, *S.INSPIRE_JOINTS):
        assert joint in doc, joint


def test_doc_tables_are_up_to_date() -> None:
    from motiontrans.recording import docgen

    doc = DOC.read_text()
    assert docgen.splice(doc) == doc, "run: python -m motiontrans.recording.docgen --write"
