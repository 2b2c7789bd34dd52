"""Content keys: same bytes and settings give the same key, any change gives another."""

from __future__ import annotations

import hashlib

from factorwind.campaign.hashing import file_digest, flight_key, map_key, settings_digest


def test_file_digest_is_the_sha256_of_the_bytes(tmp_path):
    data = bytes(range(256)) * 5000  # more than one 1 MiB chunk
    path = tmp_path / "f.bin"
    path.write_bytes(data)
    assert file_digest(path) == hashlib.sha256(data).hexdigest()


def test_settings_hash_files_by_content_not_path(tmp_path):
    a, b, c = tmp_path / "a.toml", tmp_path / "sub" / "b.toml", tmp_path / "c.toml"
    b.parent.mkdir()
    a.write_text("k = 1\n")
    b.write_text("k = 1\n")
    c.write_text("k = 2\n")
    settings = {"method": "smooth", "calibration": "ignored: replaced by the digest"}
    same = settings_digest(settings, {"calibration": str(a)})
    assert settings_digest(settings, {"calibration": str(b)}) == same
    assert settings_digest(settings, {"calibration": str(c)}) != same


def test_settings_order_does_not_matter_but_values_do():
    one = settings_digest({"method": "smooth", "lag": None}, {})
    assert settings_digest({"lag": None, "method": "smooth"}, {}) == one
    assert settings_digest({"method": "online", "lag": None}, {}) != one
    assert settings_digest({"method": "smooth", "lag": 2.0}, {}) != one


def test_flight_key_changes_with_flight_settings_and_version():
    key = flight_key("f" * 64, "s" * 64, "0.1.0")
    assert flight_key("f" * 64, "s" * 64, "0.1.0") == key
    assert flight_key("g" * 64, "s" * 64, "0.1.0") != key
    assert flight_key("f" * 64, "t" * 64, "0.1.0") != key
    assert flight_key("f" * 64, "s" * 64, "0.2.0") != key


def test_map_key_depends_on_results_in_order_and_options():
    results = [("a", "1"), ("b", "2")]
    key = map_key(results, {"resolution": None}, "0.1.0")
    assert map_key(results[::-1], {"resolution": None}, "0.1.0") != key
    assert map_key(results[:1], {"resolution": None}, "0.1.0") != key
    assert map_key(results, {"resolution": "5"}, "0.1.0") != key
