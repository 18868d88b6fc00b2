#!/usr/bin/env python3
"""Rebuild a bag whose recorder was killed (like ``ros2 bag reindex``): every complete MCAP chunk
on disk is kept (the recorder closes a chunk at least once a second).

    reindex_bag.py BAG
"""

import sys


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or args[0].startswith('-'):
        sys.stderr.write('usage: reindex_bag.py BAG\n')
        return 2
    from quav_core.errors import QuavError
    from quav_sim.record.bag_repair import reindex
    try:
        counts = reindex(args[0])
    except (QuavError, OSError) as exc:
        sys.stderr.write(f'reindex_bag.py: error: {exc}\n')
        return 2
    for topic, count in sorted(counts.items()):
        print(f'{count:>8}  {topic}')
    print(f'rebuilt {args[0]}: {sum(counts.values())} messages in {len(counts)} topics')
    return 0


if __name__ == '__main__':
    sys.exit(main())
