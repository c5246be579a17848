"""ROS_DOMAIN_ID ranges: disjoint, valid, and a block held by one claim is never handed to another."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mpc3_common import domains
from mpc3_common.domains import LOCK_DIR_VAR, MAX_DOMAIN_ID, RANGES, DomainsBusyError, claim_domains


@pytest.fixture(autouse=True)
def own_lock_dir(tmp_path, monkeypatch):
    monkeypatch.setenv(LOCK_DIR_VAR, str(tmp_path / "locks"))


def test_the_ranges_are_disjoint_valid_and_leave_the_default_domain_to_users():
    seen: set[int] = set()
    for name, ids in RANGES.items():
        assert ids.start >= 1 and ids.stop - 1 <= MAX_DOMAIN_ID, name
        assert not seen & set(ids), f"{name} overlaps another range"
        seen |= set(ids)


def test_two_claims_get_disjoint_blocks_and_a_released_block_is_free_again():
    a = claim_domains("tests", 8)
    b = claim_domains("tests", 8)
    assert a.ids == tuple(range(1, 9)) and b.ids == tuple(range(9, 17))
    a.release()
    with claim_domains("tests", 8) as c:
        assert c.ids == a.ids
    b.release()


def test_a_block_held_by_another_process_is_skipped():
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from mpc3_common.domains import claim_domains; "
         "c = claim_domains('sweep', 4); print(c.ids[0], flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(domains.__file__).parents[1]),
                                                          os.environ.get("PYTHONPATH", "")])})
    try:
        first = int(holder.stdout.readline())
        assert first == RANGES["sweep"].start
        with claim_domains("sweep", 4) as mine:
            assert mine.ids[0] == first + 4
    finally:
        holder.communicate("", timeout=10)
    with claim_domains("sweep", 4) as after:          # the holder's exit dropped its locks
        assert after.ids[0] == first


def test_a_full_range_is_refused_with_the_reason():
    held = claim_domains("bench", len(RANGES["bench"]))
    with pytest.raises(DomainsBusyError, match=r"no 1 free ROS_DOMAIN_IDs in 90\.\.101"):
        claim_domains("bench")
    held.release()
    with pytest.raises(ValueError, match="unknown purpose"):
        claim_domains("nobody")
