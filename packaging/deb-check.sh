#!/bin/bash
# deb-check.sh DEB|--base-only ROOT: installs DEB with apt into a throw-away minimal Debian 12
# (a copy of a debootstrap kept in ROOT/base), checks the commands, a simulated mission, a mission of the
# launcher over ROS 2 against `ess sim-robot`, then `apt purge` and that nothing of ess is
# left. Prints PASS/FAIL per check; exit status 1 if any failed. Run as root (make deb-check).
set -uo pipefail

DEB=$(readlink -m -- "${1:?usage: deb-check.sh DEB ROOT}")
TOP=$(readlink -m "${2:?usage: deb-check.sh DEB ROOT}")
BASE=$TOP/base    # debootstrap of bookworm, made once
RUN=$TOP/run      # copy of BASE for this check, made anew each time
ARCHIVES=$TOP/archives  # the .debs apt downloaded, kept between runs
SUITE=bookworm
T0=$SECONDS
PASSED=() FAILED=() MOUNTS=() BG=()

log() { printf '\n== %s (%ds)\n' "$*" $((SECONDS - T0)); }
pass() { PASSED+=("$1"); echo "PASS: $1"; }
fail() { FAILED+=("$1"); echo "FAIL: $1"; }
check() {  # check NAME COMMAND...: PASS if COMMAND succeeds
    local name=$1; shift
    if "$@"; then pass "$name"; else fail "$name"; fi
}
in_root() { chroot "$RUN" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root \
    LANG=C.UTF-8 DEBIAN_FRONTEND=noninteractive "$@"; }

cleanup() {
    local pid m
    for pid in "${BG[@]}"; do kill "$pid" 2>/dev/null && wait "$pid" 2>/dev/null; done
    for ((m = ${#MOUNTS[@]} - 1; m >= 0; m--)); do umount "${MOUNTS[m]}" || umount -l "${MOUNTS[m]}"; done
    MOUNTS=()
}
trap cleanup EXIT
trap 'exit 130' INT TERM
mount_in_root() {  # mount_in_root TYPE DIR: a fresh proc or tmpfs, unmounted by cleanup
    mount -t "$1" "ess-check-$1" "$RUN$2" && MOUNTS+=("$RUN$2")
}
no_mounts_under() { ! grep -q " $1/" /proc/mounts; }

[ "$(id -u)" = 0 ] || { echo "deb-check: run as root (debootstrap, chroot)"; exit 2; }
[ -f "$DEB" ] || [ "$1" = --base-only ] || { echo "deb-check: no $DEB (make deb)"; exit 2; }
for tool in debootstrap; do
    command -v $tool >/dev/null || { apt-get update -qq && apt-get install -y -qq $tool >/dev/null; }
done

# --- the clean Debian 12 ------------------------------------------------------------------
# The mirror of this machine's own apt sources (deb822 or one-line format).
MIRROR=$(sed -n 's/^URIs: *\([^ ]*\/debian\)\/\?$/\1/p' /etc/apt/sources.list.d/*.sources 2>/dev/null | head -1)
[ -n "$MIRROR" ] || MIRROR=$(awk '$1 == "deb" && $3 ~ /^bookworm$/ {print $2; exit}' /etc/apt/sources.list 2>/dev/null)
MIRROR=${MIRROR:-http://deb.debian.org/debian}
if [ ! -f "$BASE/.ess-base-done" ] || [ ! -x "$BASE/bin/systemctl" ]; then
    log "debootstrap --variant=minbase $SUITE from $MIRROR into $BASE (once)"
    no_mounts_under "$BASE" || { echo "deb-check: something is mounted under $BASE"; exit 2; }
    rm -rf --one-file-system "$BASE"
    mkdir -p "$TOP"
    debootstrap --variant=minbase $SUITE "$BASE" "$MIRROR" >"$TOP/debootstrap.log" 2>&1 \
        || { echo "deb-check: debootstrap failed, see $TOP/debootstrap.log"; exit 2; }
    # The same suites and mirrors as this machine (updates and security included) if it runs
    # bookworm, else bookworm and its updates from the mirror.
    rm -f "$BASE/etc/apt/sources.list"
    for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.sources; do
        [ -f "$f" ] && grep -q "bookworm" "$f" && cp "$f" "$BASE$f"
    done
    ls "$BASE"/etc/apt/sources.list "$BASE"/etc/apt/sources.list.d/*.sources >/dev/null 2>&1 ||
        printf 'deb %s %s main\ndeb %s %s-updates main\n' "$MIRROR" $SUITE "$MIRROR" $SUITE \
            >"$BASE/etc/apt/sources.list"
    chroot "$BASE" apt-get update -qq || { echo "deb-check: apt-get update in $BASE failed"; exit 2; }
    # A robot's Debian runs systemd: the unit is checked by it, not only read.
    chroot "$BASE" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        systemd >>"$TOP/debootstrap.log" 2>&1 || { echo "deb-check: systemd into $BASE failed"; exit 2; }
    chroot "$BASE" apt-get clean
    touch "$BASE/.ess-base-done"
fi
[ "$1" = --base-only ] && exit 0

log "fresh root $RUN from $BASE"
no_mounts_under "$RUN" || { echo "deb-check: something is mounted under $RUN"; exit 2; }
rm -rf --one-file-system "$RUN"
cp -a "$BASE" "$RUN"
rm -f "$RUN/.ess-base-done"
mkdir -p "$ARCHIVES"
cp "$ARCHIVES"/*.deb "$RUN/var/cache/apt/archives/" 2>/dev/null
# Python, Fast DDS and OpenMP want /proc; Fast DDS's shared-memory transport /dev/shm.
mount_in_root proc /proc || { echo "deb-check: cannot mount /proc in $RUN"; exit 2; }
mkdir -p "$RUN/dev/shm" && mount_in_root tmpfs /dev/shm

snapshot() {  # every path of the root but the package manager's own books and scratch space
    (cd "$RUN" && find . -xdev \( -path ./proc -o -path ./dev -o -path ./tmp -o -path ./run \
        -o -path ./var/cache/apt -o -path ./var/cache/debconf -o -path ./var/cache/ldconfig \
        -o -path ./var/lib/apt -o -path ./var/lib/dpkg -o -path ./var/log/apt \
        -o -path ./var/log/dpkg.log -o -path ./var/log/alternatives.log \) -prune -o -print | sort)
}
snapshot >"$TOP/s0-clean.txt"

# --- install --------------------------------------------------------------------------------
log "apt-get install ./$(basename "$DEB")"
cp "$DEB" "$RUN/tmp/"
DEB_IN=/tmp/$(basename "$DEB")
if ! in_root apt-get install -y -q "$DEB_IN" >"$TOP/install.log" 2>&1; then
    in_root apt-get update -qq && in_root apt-get install -y -q "$DEB_IN" >"$TOP/install.log" 2>&1
fi
status=$(in_root dpkg-query -W -f='${Status}' ess 2>&1)
check "apt-get install ./$(basename "$DEB") on a clean Debian 12 ($status)" \
    test "$status" = "install ok installed"
cp "$RUN"/var/cache/apt/archives/*.deb "$ARCHIVES/" 2>/dev/null
grep -E "newly installed|^(Need to get|After this operation)" "$TOP/install.log"
echo "Depends: $(dpkg-deb -f "$DEB" Depends)"
touch "$RUN/tmp/installed.stamp"
snapshot >"$TOP/s1-installed.txt"
in_root dpkg-query -L ess | sed 's|^|.|' | sort >"$TOP/ess-files.txt"
# Who runs ess by hand has a home of their own (matplotlib keeps its font cache there).
mkdir -p "$RUN/tmp/ess-check/home"
by_hand() { in_root env HOME=/tmp/ess-check/home "$@"; }

# --- the commands -------------------------------------------------------------------------
log "ess --version, --help, robot --help"
version=$(by_hand ess --version 2>&1)
echo "$version"
check "ess --version names OctoMap and PCL" grep -q "OctoMap 1\..*PCL 1\." <<<"$version"
check "ess --help" by_hand sh -c 'ess --help >/dev/null'
check "ess robot --help" by_hand sh -c 'ess robot --help | grep -q -- --prior'
check "ess-robot-launch is on PATH" in_root sh -c 'command -v ess-robot-launch'
check "import rclpy, nav2_msgs.action in /opt/venvs/ess" by_hand /opt/venvs/ess/bin/python -c '
import rclpy, nav2_msgs.action, nav2_msgs.srv
from nav2_msgs.action import NavigateToPose
goal = NavigateToPose.Goal()
goal.pose.header.frame_id = "map"
print("rclpy", rclpy.__file__, "| nav2_msgs", nav2_msgs.__file__)'

# --- a world and a mission in the simulator -------------------------------------------------
# The small hall of tests/python/conftest.py and the coarse settings of test_ros_mission.py.
W=$RUN/tmp/ess-check
mkdir -p "$W"
cat >"$W/hall.csv" <<'EOF'
# hall: 16 10 4
# resolution: 0.1
# start: 1.5 1.5
name,x,y,z,roll,pitch,yaw,template
robot1,5.0,5.0,0,0,0,0,manipulator_a
robot2,11.0,5.0,0,0,0,180,manipulator_b
closet1,8.0,1.0,0,0,0,0,closet_a
closet2,8.0,9.0,0,0,0,0,closet_b
wall1,8.0,5.0,0,0,0,90,fence_c
EOF
cat >"$W/config.yaml" <<'EOF'
planner: {candidate_step_m: 1.0, candidate_offset_m: 0.5, sps: 3}
robot: {inflation_radius_m: 0.4}
tls: {preset: BLK360-0.11}
lidar: {h_step_deg: 1.0, v_step_deg: 2.0}
nbs: {candidates: 12, min_candidates: 4, neighbourhood_m: 8.0, gain_step_deg: 3.0,
      gain_threshold: 50, max_sps: 5}
ros: {lidar_reliability: reliable, lidar_depth: 100, cloud_min_travel_m: 0.0,
      cloud_min_turn_deg: 0.0, pose_type: odometry, pose_topic: /sim/odom}
EOF
log "ess world build, ess simulate"
check "ess world build (small hall)" by_hand sh -c 'ess world build /tmp/ess-check/hall.csv \
    -o /tmp/ess-check/world --density 50 >/tmp/ess-check/world.log 2>&1'
tr '\r' '\n' <"$W/world.log" | grep -E "objects of|model.bt:"
check "ess simulate (3 PK + 2 NBS scans)" by_hand sh -c 'ess simulate /tmp/ess-check/world \
    --config /tmp/ess-check/config.yaml -o /tmp/ess-check/sim >/tmp/ess-check/sim.log 2>&1'
tr '\r' '\n' <"$W/sim.log" | grep "mission stopped"
check "ess simulate wrote its mission folder" test -s "$W/sim/journal.jsonl" -a -s "$W/sim/static.bt" \
    -a -s "$W/sim/tls.laz" -a -s "$W/sim/coverage.png"

# --- the launcher: a mission over ROS 2 -----------------------------------------------------
log "ess-robot-launch with a test /etc/ess against ess sim-robot (ROS 2, loopback)"
DOMAIN=$((100 + RANDOM % 100))
cp "$W/config.yaml" "$RUN/etc/ess/config.yaml"
sed -i -e 's|^ESS_PRIOR=.*|ESS_PRIOR=/tmp/ess-check/world|' \
    -e 's|^ESS_ARGS=.*|ESS_ARGS="--sim-time --wait 60"|' \
    -e "s|^ROS_DOMAIN_ID=.*|ROS_DOMAIN_ID=$DOMAIN|" \
    -e 's|^FASTDDS_BUILTIN_TRANSPORTS=.*|ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST|' \
    "$RUN/etc/ess/robot.env"
grep -v '^#' "$RUN/etc/ess/robot.env" | grep .
by_hand env ROS_DOMAIN_ID=$DOMAIN ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    ROS_LOG_DIR=/tmp/ess-check/sim-ros-log ess sim-robot /tmp/ess-check/world \
    --config /etc/ess/config.yaml --speed 30 --until-stop --duration 600 \
    >"$TOP/sim-robot.log" 2>&1 &
BG+=($!)
# As systemd starts the unit: its ExecStart in its WorkingDirectory, no HOME, no LANG.
unit=$RUN/lib/systemd/system/ess-robot.service
exec_start=$(sed -n 's/^ExecStart=//p' "$unit")
workdir=$(sed -n 's/^WorkingDirectory=//p' "$unit")
chroot "$RUN" /usr/bin/env -i PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    sh -c 'cd "$1" && exec timeout 600 $2' sh "$workdir" "$exec_start" >"$TOP/launch.log" 2>&1
status=$?
tr '\r' '\n' <"$TOP/launch.log" | grep -e '^ess-robot-launch:' -e '^mission stopped' -e rror
check "ess-robot-launch ran a whole mission (exit 0)" test $status = 0
mission=$(sed -n 's/^ess-robot-launch: mission folder \([^ ]*\) .*/\1/p' "$TOP/launch.log")
check "the mission folder is under /var/lib/ess/missions" test -n "$mission" -a -d "$RUN$mission"
journal=$RUN$mission/journal.jsonl
check "the journal's last line: stop, reached 5 scanning positions" \
    grep -q '"event": *"stop".*reached 5 scanning positions' <(tail -n 1 "$journal" 2>/dev/null)
check "the mission wrote static.bt, dynamic.bt, lidar.laz, trajectory.csv, mission.png" \
    test -s "$RUN$mission/static.bt" -a -s "$RUN$mission/dynamic.bt" -a -s "$RUN$mission/lidar.laz" \
    -a -s "$RUN$mission/trajectory.csv" -a -s "$RUN$mission/mission.png"
check "ROS 2 logs in /var/log/ess/ros" test -n "$(ls -A "$RUN/var/log/ess/ros" 2>/dev/null)"
wait "${BG[@]}" 2>/dev/null
BG=()
tail -n 1 "$TOP/sim-robot.log"

printf 'ESS_PRIOR=/nonexistent\n' >"$W/bad.env"
out=$(in_root env ESS_ROBOT_ENV=/tmp/ess-check/bad.env ess-robot-launch 2>&1)
check "ess-robot-launch with a missing twin: exit 2, one line ($out)" test $? = 2 -a -n "$out"
out=$(in_root ess-robot-launch --resume 2>&1)  # the mission above ended: no checkpoint left
check "ess-robot-launch --resume with nothing to resume: exit 2, one line ($out)" \
    test $? = 2 -a "$(echo "$out" | wc -l)" = 1

# --- the systemd unit ---------------------------------------------------------------------
log "ess-robot.service"
check "ess-robot.service installed" test -f "$unit"
check "ess-robot.service runs the launcher" grep -q '^ExecStart=/usr/bin/ess-robot-launch$' "$unit"
enabled=$(in_root systemctl is-enabled ess-robot.service 2>&1)
check "ess-robot.service is not enabled (systemctl is-enabled: $enabled)" test "$enabled" = disabled
out=$(in_root systemd-analyze verify ess-robot.service 2>&1)
check "systemd-analyze verify ess-robot.service" test -z "$out"
[ -n "$out" ] && echo "$out" | head -n 5

# Nothing may have been written into the venv at run time (byte code is compiled at build).
written=$(find "$RUN/opt/venvs/ess" -newer "$RUN/tmp/installed.stamp" 2>/dev/null | head -n 5)
check "nothing written under /opt/venvs/ess at run time" test -z "$written"
[ -n "$written" ] && echo "$written"

# --- purge ----------------------------------------------------------------------------------
log "apt-get purge ess"
in_root apt-get purge -y -q ess >"$TOP/purge.log" 2>&1
purge_status=$?
grep "^ess:" "$TOP/purge.log"
check "apt-get purge -y ess" test $purge_status = 0
check "dpkg knows no ess" test -z "$(in_root dpkg-query -W -f='${db:Status-Abbrev}' ess 2>/dev/null)"
for p in /opt/venvs/ess /opt/venvs /etc/ess /usr/bin/ess /usr/bin/ess-robot-launch \
         /lib/systemd/system/ess-robot.service /var/log/ess /var/cache/ess /usr/share/doc/ess; do
    check "gone: $p" test ! -e "$RUN$p" -a ! -L "$RUN$p"
done
# The mission folders are the robot's data: purge keeps them (and says so), nothing else.
check "kept: the mission folder (the robot's data), alone in /var/lib/ess" \
    test "$(cd "$RUN" && find ./var/lib/ess -mindepth 1 -maxdepth 2)" = "./var/lib/ess/missions
.$mission"
snapshot | grep -v -e '^\./var/lib/ess\(/missions\)\?$' -e "^\.$mission" >"$TOP/s2-purged.txt"
# Left: a file of the package (not a folder that was there before it), a file written after
# the installation, or one its maintainer scripts wrote that names ess.
left=$( (comm -23 "$TOP/ess-files.txt" "$TOP/s0-clean.txt" | comm -12 - "$TOP/s2-purged.txt"
         comm -13 "$TOP/s1-installed.txt" "$TOP/s2-purged.txt"
         comm -13 "$TOP/s0-clean.txt" "$TOP/s2-purged.txt" | grep -E '(^|/)ess([-_.]|$)') | sort -u)
check "nothing else of ess left (package files, files written since, ess-named files)" test -z "$left"
[ -n "$left" ] && echo "$left" | head -n 20
in_root apt-get autoremove --purge -y -q >>"$TOP/purge.log" 2>&1
check "apt-get autoremove --purge of its dependencies" test $? = 0

cleanup
echo
echo "deb-check: $(basename "$DEB") in a clean Debian 12, $((SECONDS - T0)) s"
echo "${#PASSED[@]} passed, ${#FAILED[@]} failed"
for f in "${FAILED[@]}"; do echo "  FAIL: $f"; done
[ ${#FAILED[@]} = 0 ] && echo "deb-check: PASS" || { echo "deb-check: FAIL"; exit 1; }
