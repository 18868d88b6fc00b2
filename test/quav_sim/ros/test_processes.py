"""The node processes' Fast DDS profile (quav_sim.ros.processes.set_dds_profile): the one-host
profile for a run on one host, lockstep or real time, the network's for a run spread over
hosts, and a profile the user named wins; the one-host file sets the writers' heartbeat to
50 ms and the participants' announcements to 0.5 s, nothing else."""

import os
import xml.etree.ElementTree as ET

from quav_sim.ros.processes import ONE_HOST_DDS_PROFILE, set_dds_profile

NS = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_one_host_runs_get_the_one_host_profile_and_spread_runs_the_network_s():
    env = {}
    set_dds_profile(env, None)
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == ONE_HOST_DDS_PROFILE
    env = {}
    set_dds_profile(env, '/x/lossy_network.xml')
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/x/lossy_network.xml'


def test_a_profile_the_user_named_wins():
    for var in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        env = {var: '/mine.xml'}
        set_dds_profile(env, None)
        assert env == {var: '/mine.xml'}


def test_the_one_host_profile_sets_the_heartbeat_and_the_announcements_only():
    assert os.path.isfile(ONE_HOST_DDS_PROFILE)
    root = ET.parse(ONE_HOST_DDS_PROFILE).getroot()
    assert [child.tag.split('}')[1] for child in root] == ['participant', 'data_writer']
    for child in root:
        assert child.get('is_default_profile') == 'true'
    writer = root.find('dds:data_writer', NS)
    times = writer.find('dds:times', NS)
    assert [child.tag.split('}')[1] for child in times] == ['heartbeatPeriod']
    period = times.find('dds:heartbeatPeriod', NS)
    assert (period.find('dds:sec', NS).text, period.find('dds:nanosec', NS).text) == (
        '0', '50000000')
    # The participant: its announcement period and nothing else (the discovery range, the
    # peers and the transports are ROS's).
    discovery = root.find('dds:participant/dds:rtps/dds:builtin/dds:discovery_config', NS)
    assert [child.tag.split('}')[1] for child in discovery] == ['leaseAnnouncement']
    assert [e.tag.split('}')[1] for e in root.find('dds:participant', NS).iter()] == [
        'participant', 'rtps', 'builtin', 'discovery_config', 'leaseAnnouncement', 'sec',
        'nanosec']
    announce = discovery.find('dds:leaseAnnouncement', NS)
    assert (announce.find('dds:sec', NS).text, announce.find('dds:nanosec', NS).text) == (
        '0', '500000000')
