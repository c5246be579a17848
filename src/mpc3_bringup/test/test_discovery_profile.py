"""The runner's quick-discovery Fast DDS profile: shipped, valid, set only for its own process and only if unset."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from mpc3_bringup.discovery_profile import PROFILES_VAR, quick_discovery, quick_discovery_profile

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_announces_every_half_second_as_the_default_participant():
    root = ET.parse(quick_discovery_profile()).getroot()
    participant = root.find("f:participant", NS)
    assert participant.get("is_default_profile") == "true"
    period = participant.find("f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement", NS)
    assert int(period.find("f:sec", NS).text) + int(period.find("f:nanosec", NS).text) * 1e-9 == 0.5


def test_it_names_the_profile_while_open_and_restores_the_environment():
    env: dict[str, str] = {}
    with quick_discovery(env) as applied:
        assert applied and env[PROFILES_VAR] == str(quick_discovery_profile())
    assert PROFILES_VAR not in env


def test_a_profile_the_user_set_is_left_alone():
    env = {PROFILES_VAR: "/home/me/my_profiles.xml"}
    with quick_discovery(env) as applied:
        assert not applied and env[PROFILES_VAR] == "/home/me/my_profiles.xml"
    assert env[PROFILES_VAR] == "/home/me/my_profiles.xml"
