"""Hosts on a real network inside this machine: network namespaces joined by veth pairs and a
bridge, for the tests of runs spread over several machines (root needed).

    with Network(['a', 'b', 'c']) as net:
        net.run('b', ['python', ...])          # a process on host b (10.x.0.2)
        net.link_down('b'); net.link_up('b')   # b's cable out and back in
        net.drop_percent('b', 5)               # nftables numgen random drops on b
        net.drop_percent('b', 5, peer='c')     # only between b and c
        net.rate_limit('b', '2mbit')           # tc tbf on both ends of b's cable

Every namespace, veth and qdisc is made under a name unique to this object and removed on
exit, also when the body fails (removing a namespace removes its veth ends, qdiscs and
nftables tables with it).
"""

import os
import shutil
import subprocess
import uuid


def _ip(*args: str) -> None:
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


def why_not_available() -> str | None:
    """None when namespaces can be made here, else the reason (for pytest.skip)."""
    if shutil.which('ip') is None:
        return '`ip` (iproute2) is not installed'
    if os.geteuid() != 0:
        return 'network namespaces need root'
    probe = f'quavprobe{uuid.uuid4().hex[:6]}'
    try:
        _ip('netns', 'add', probe)
    except subprocess.CalledProcessError as exc:
        return f'`ip netns add` is not permitted here: {exc.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'delete', probe], capture_output=True)
    return None


class Network:
    """Namespaces ``<tag>-<host>`` with one veth each into a bridge in ``<tag>-br``; host i
    (from 1) has the address 10.<net>.0.i/24 and nothing else but its loopback."""

    def __init__(self, hosts: list[str], subnet: int = 77):
        self.tag = f'q{uuid.uuid4().hex[:5]}'
        self.hosts = list(hosts)
        self.bridge_ns = f'{self.tag}-br'
        self.address = {h: f'10.{subnet}.0.{i}' for i, h in enumerate(self.hosts, start=1)}
        self._made: list[str] = []

    def ns(self, host: str) -> str:
        """The namespace of ``host``."""
        return f'{self.tag}-{host}'

    def dev(self, host: str) -> str:
        """``host``'s end of its cable (inside its namespace)."""
        return f'{self.tag}{host}'

    def bridge_dev(self, host: str) -> str:
        """The bridge's end of ``host``'s cable (inside the bridge namespace)."""
        return f'{self.tag}{host}br'

    def __enter__(self) -> 'Network':
        try:
            self._build()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _build(self) -> None:
        _ip('netns', 'add', self.bridge_ns)
        self._made.append(self.bridge_ns)
        _ip('-n', self.bridge_ns, 'link', 'add', 'br0', 'type', 'bridge')
        _ip('-n', self.bridge_ns, 'link', 'set', 'br0', 'up')
        for host in self.hosts:
            ns = self.ns(host)
            _ip('netns', 'add', ns)
            self._made.append(ns)
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('link', 'add', self.dev(host), 'netns', ns, 'type', 'veth',
                'peer', 'name', self.bridge_dev(host), 'netns', self.bridge_ns)
            _ip('-n', ns, 'addr', 'add', f'{self.address[host]}/24', 'dev', self.dev(host))
            _ip('-n', ns, 'link', 'set', self.dev(host), 'up')
            # Multicast (DDS discovery) leaves by the cable: the namespace has no other route.
            _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', self.dev(host))
            _ip('-n', self.bridge_ns, 'link', 'set', self.bridge_dev(host), 'master', 'br0')
            _ip('-n', self.bridge_ns, 'link', 'set', self.bridge_dev(host), 'up')

    def close(self) -> None:
        """Remove every namespace made (their veths, qdiscs and nftables tables go too)."""
        for ns in reversed(self._made):
            subprocess.run(['ip', 'netns', 'delete', ns], capture_output=True)
        self._made.clear()

    def leftovers(self) -> list[str]:
        """Namespaces of this object still on the machine (empty after close)."""
        out = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
        return [line.split()[0] for line in out.splitlines() if line.startswith(self.tag)]

    def command(self, host: str, argv: list[str]) -> list[str]:
        """``argv`` run inside ``host``'s namespace."""
        return ['ip', 'netns', 'exec', self.ns(host), *argv]

    def run(self, host: str, argv: list[str], **popen) -> subprocess.Popen:
        """Start ``argv`` on ``host``."""
        return subprocess.Popen(self.command(host, argv), **popen)

    # -- faults of one host's cable ------------------------------------------------------------

    def link_down(self, host: str) -> None:
        """Pull ``host``'s cable (both ends down)."""
        _ip('-n', self.bridge_ns, 'link', 'set', self.bridge_dev(host), 'down')

    def link_up(self, host: str) -> None:
        """Plug it back in."""
        _ip('-n', self.bridge_ns, 'link', 'set', self.bridge_dev(host), 'up')

    def drop_percent(self, host: str, percent: int, peer: str | None = None) -> None:
        """Drop ``percent`` % of the packets into and out of ``host`` at random (nftables
        ``numgen random``, in ``host``'s namespace); with ``peer``, only those from and to that
        host."""
        into = f'ip saddr {self.address[peer]} ' if peer else ''
        out_of = f'ip daddr {self.address[peer]} ' if peer else ''
        rules = (f'table inet quavloss {{\n'
                 f'  chain input {{\n'
                 f'    type filter hook input priority 0; policy accept;\n'
                 f'    iifname "{self.dev(host)}" {into}numgen random mod 100 < {percent} '
                 f'counter drop\n'
                 f'  }}\n'
                 f'  chain output {{\n'
                 f'    type filter hook output priority 0; policy accept;\n'
                 f'    oifname "{self.dev(host)}" {out_of}numgen random mod 100 < {percent} '
                 f'counter drop\n'
                 f'  }}\n'
                 f'}}\n')
        subprocess.run(self.command(host, ['nft', '-f', '-']), input=rules, text=True,
                       check=True, capture_output=True)

    def dropped_packets(self, host: str) -> int:
        """Packets the rules of ``drop_percent`` dropped so far (both ways)."""
        listing = subprocess.run(self.command(host, ['nft', 'list', 'table', 'inet', 'quavloss']),
                                 capture_output=True, text=True, check=True).stdout
        return sum(int(line.split('counter packets ')[1].split()[0])
                   for line in listing.splitlines() if 'counter packets ' in line)

    def rate_limit(self, host: str, rate: str, burst: str = '32kbit',
                   latency: str = '200ms') -> None:
        """Cap ``host``'s cable at ``rate`` both ways (tc tbf on both of its ends)."""
        for ns, dev in ((self.ns(host), self.dev(host)),
                        (self.bridge_ns, self.bridge_dev(host))):
            subprocess.run(['ip', 'netns', 'exec', ns, 'tc', 'qdisc', 'add', 'dev', dev, 'root',
                            'tbf', 'rate', rate, 'burst', burst, 'latency', latency],
                           check=True, capture_output=True, text=True)

    def add_delay(self, host: str, delay: str) -> str | None:
        """Delay ``host``'s outgoing packets (tc netem); None, or the reason it cannot."""
        done = subprocess.run(['ip', 'netns', 'exec', self.ns(host), 'tc', 'qdisc', 'add', 'dev',
                               self.dev(host), 'root', 'netem', 'delay', delay],
                              capture_output=True, text=True)
        if done.returncode != 0:
            return f'tc netem is not available in this kernel: {done.stderr.strip()}'
        return None
