"""The one fingerprint function: canonical JSON (or bytes) digested the same way everywhere."""

import hashlib
from pathlib import Path

from arp_lightning.encoder import joined_fingerprint
from arp_lightning.fingerprint import canonical_json, file_digest, fingerprint


def test_equal_settings_give_equal_fingerprints_whatever_their_key_order():
    assert fingerprint({"a": 1, "b": [1, 2]}) == fingerprint({"b": [1, 2], "a": 1})
    assert fingerprint({"a": 1}) != fingerprint({"a": 2})
    assert fingerprint(("x", 1)) == fingerprint(["x", 1])  # a tuple is a JSON array


def test_values_json_cannot_hold_are_their_text():
    assert canonical_json({"store": Path("data/train.h5")}) == '{"store": "data/train.h5"}'
    assert fingerprint([Path("data/train.h5")]) == fingerprint(["data/train.h5"])


def test_the_values_the_ledgers_were_keyed_by():
    """The digest of settings the results ledgers and the stages' markers record: sha256 of
    the canonical JSON of the parts (as a list), its first 16 hex digits."""
    assert fingerprint([{"b": 1, "a": [1, 2]}, [Path("x/y"), "z"]]) == "75af0c139fe97fb4"
    assert fingerprint(b"frame") == hashlib.sha256(b"frame").hexdigest()[:16] == "9dff50df08c63581"


def test_a_files_digest_is_of_its_bytes(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_bytes(b"model: {}\n" * 200_000)  # more than one block
    assert file_digest(path) == hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def test_an_encoders_identity_is_the_fingerprint_of_its_parts_one_after_another():
    """What encoder and reward-model fingerprints (in every label and ledger) are made of."""
    described = {"encoder": "open_clip", "model": "X", "weights": "file:a",
                 "config": {"b": [1, 2], "a": 1.5}}
    assert joined_fingerprint(described, {"p": "q"}, "abc") == "329c6dd1e66e980b"
    assert joined_fingerprint("abc") == fingerprint("abc")
