#!/usr/bin/env bash
# `make demo`: not available yet. The end-to-end demo (nodes, simulated drivers, plan service,
# executor, bag) is issue 8; until it lands this target says so instead of pretending.
echo "make demo: the end-to-end demo is not implemented yet (see README, 'Status')." >&2
exit 1
