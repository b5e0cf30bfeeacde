# Sourced by scripts/demo.sh and scripts/docker-test.sh: a private ROS domain id for one run.
#
# Which ids are safe. Fast DDS uses the RTPS default ports of a domain id D (participant p):
#     discovery multicast 7400 + 250 D,      user multicast 7401 + 250 D,
#     discovery unicast   7410 + 250 D + 2p, user unicast   7411 + 250 D + 2p.
# A port inside the kernel's ephemeral range (Linux default 32768-60999,
# /proc/sys/net/ipv4/ip_local_port_range) can be taken by any outgoing connection, so the
# participant then fails to open it; a port above 65535 does not exist. That leaves
#     D = 0..101    (7411 + 250 * 101 + 2p <= 32767 for p <= 53 participants), and
#     D = 215..232  (7400 + 250 * 215 >= 61000; 7411 + 250 * 232 + 2p <= 65535 for p <= 62),
# the ranges the ROS 2 documentation gives ("The ROS_DOMAIN_ID"). The tests use 1..100
# (tests/rosutil.py); the demo and the container test use 215..232 (18 ids, a run has fewer
# than 10 participants). The id is locked with flock on $RCDPR_DOMAIN_LOCK_DIR (default /tmp)
# /rcdpr-ros-domain-<id>.lock, the scheme of tests/rosutil.py, so parallel runs on this machine
# never share a domain; the lock is held while this shell (and any child) runs.

RCDPR_DOMAIN_FIRST=215
RCDPR_DOMAIN_LAST=232

# ros_domain_is_safe ID: true when ID is in 0..101 or 215..232.
ros_domain_is_safe() {
    case "$1" in ''|*[!0-9]*) return 1 ;; esac
    { [ "$1" -ge 0 ] && [ "$1" -le 101 ]; } || { [ "$1" -ge 215 ] && [ "$1" -le 232 ]; }
}

# claim_ros_domain: lock a free id of RCDPR_DOMAIN_FIRST..RCDPR_DOMAIN_LAST and set
# RCDPR_DOMAIN to it (the search starts at an offset derived from this shell's pid); returns 1
# with RCDPR_DOMAIN empty if all are held.
claim_ros_domain() {
    local n=$(( RCDPR_DOMAIN_LAST - RCDPR_DOMAIN_FIRST + 1 )) k d fd
    local dir="${RCDPR_DOMAIN_LOCK_DIR:-/tmp}"
    RCDPR_DOMAIN=""
    for (( k = 0; k < n; k++ )); do
        d=$(( RCDPR_DOMAIN_FIRST + ($$ + k) % n ))
        exec {fd}>"$dir/rcdpr-ros-domain-$d.lock" || continue
        if flock -n "$fd"; then RCDPR_DOMAIN=$d; return 0; fi
        exec {fd}>&-
    done
    return 1
}
