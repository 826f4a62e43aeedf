#!/usr/bin/env bash
# The Debian packages as an operator uses them: `cpack -G DEB` in the build directory, the
# three .debs installed with dpkg -i on this machine, himmd started with its unit's own
# command line as the `himm` user the package made, `himmctl status` answered; then every
# package purged and what the test made removed. Needs root.
#
#   deb_test.sh BUILD_DIR
set -euo pipefail
build="$1"
work="$(mktemp -d /tmp/himm-deb-XXXXXX)"
had_user=0
getent passwd himm > /dev/null && had_user=1
had_state=0
[ -e /var/lib/himm ] && had_state=1
himmd_pid=""
cleanup() {
  [ -z "$himmd_pid" ] || kill "$himmd_pid" 2>/dev/null || true
  [ -z "$himmd_pid" ] || wait "$himmd_pid" 2>/dev/null || true
  dpkg --purge libhimm-client-dev himm-recorder himm-tools himmd > /dev/null 2>&1 || true
  [ "$had_user" = 1 ] || userdel himm 2>/dev/null || true
  [ "$had_user" = 1 ] || groupdel himm 2>/dev/null || true
  [ "$had_state" = 1 ] || rm -rf /var/lib/himm
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "deb_test: $*" >&2; [ ! -f "$work/himmd.log" ] || tail -20 "$work/himmd.log" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || fail "needs root (dpkg -i)"
for p in himmd himm-tools himm-recorder libhimm-client-dev; do
  ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok" ||
    fail "$p is already installed on this machine; the test will not replace it"
done

(cd "$build" && cpack -G DEB -B "$work/packages") > "$work/cpack.log" 2>&1 ||
  fail "cpack: $(tail -20 "$work/cpack.log")"
debs=("$work"/packages/himmd_*.deb "$work"/packages/himm-tools_*.deb
      "$work"/packages/himm-recorder_*.deb "$work"/packages/libhimm-client-dev_*.deb)
for d in "${debs[@]}"; do [ -f "$d" ] || fail "not made: $d"; done
dpkg -i "${debs[@]}" > "$work/dpkg.log" 2>&1 || fail "dpkg -i: $(tail -20 "$work/dpkg.log")"

getent passwd himm > /dev/null || fail "installing himmd made no himm user"
[ "$(stat -c %G /etc/himm/himmd.yaml)" = himm ] || fail "/etc/himm/himmd.yaml is not the himm group's"
for f in /usr/bin/himmd /usr/bin/himmctl /usr/bin/himm-sim /usr/lib/systemd/system/himmd.service \
         /usr/bin/himm-recorder /usr/lib/systemd/system/himm-recorder.service \
         /usr/share/himm/himm-recorder.example.yaml \
         /usr/lib/libhimm_client.so.0.1 /usr/lib/cmake/himm/himmConfig.cmake; do
  [ -e "$f" ] || fail "not installed: $f"
done
for u in himm-recorder himmd; do
  unit=/usr/lib/systemd/system/$u.service
  systemd-analyze verify "$unit" > "$work/verify.log" 2>&1 ||
    fail "systemd-analyze verify $u: $(cat "$work/verify.log")"
done
/usr/bin/himm-recorder --help > /dev/null || fail "himm-recorder --help failed"

# The unit's command line, as systemd would run it: its user, its state directory; with a
# domain, partition and loopback of the test's own, so that nothing else hears it.
read -r -a command <<< "$(sed -n 's/^ExecStart=//p' "$unit")"
[ "${command[0]}" = /usr/bin/himmd ] || fail "ExecStart runs ${command[0]}"
mkdir -p /var/lib/himm && chown himm:himm /var/lib/himm && chmod 0750 /var/lib/himm
domain=$((100 + $$ % 100))
partition="himm-deb-$$"
(cd /var/lib/himm && exec setpriv --reuid=himm --regid=himm \
   --init-groups "${command[@]}" --domain "$domain" --partition "$partition" \
   --set "dds.interfaces=[127.0.0.1]" --set "dds.initial_peers=[127.0.0.1]") \
  > "$work/himmd.log" 2>&1 &
himmd_pid=$!
status="$(/usr/bin/himmctl --domain "$domain" --partition "$partition" --peer 127.0.0.1 \
            --interface 127.0.0.1 --timeout 20000 --json status)" ||
  fail "himmctl status did not get an answer: $status"
grep -q '"version": "0.1.0"' <<< "$status" || fail "unexpected status: $status"
[ "$(stat -c %U /var/lib/himm/himm.db)" = himm ] || fail "the database is not the himm user's"
kill -TERM "$himmd_pid"
wait "$himmd_pid" || fail "himmd did not stop cleanly"
himmd_pid=""
echo "deb_test: ${debs[*]##*/} installed, himmd served as user himm, purged"
