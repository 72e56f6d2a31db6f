#!/usr/bin/env bash
# The fresh-machine check: CI's command on a bare Debian bookworm. Makes a minbase root with
# debootstrap (once, kept in DIR/base), then for each run copies it, mounts /proc, /sys (with
# its cgroup file systems) and /dev, clones the repository's HEAD into /root/spreadsense, and
# runs `bash .ci/run` there in chroot with CI=true and an otherwise empty environment. The
# root has no /etc/hosts, the host's name and no package of the project installed: what a new
# CI runner or user has.
#   tests/fresh_root.sh [--runs N] [--load N] [--keep] [DIR]      (as root; DIR: /var/tmp/ss-fresh-root)
# --load N runs `stress-ng --cpu N` beside the runs (the issue-18 check: --runs 3 --load 2);
# --keep leaves the last root in DIR/root-N for a look. Each run's output is DIR/run-N.log.
# The sandbox's TLS proxy CA (any /usr/local/share/ca-certificates/*.crt of this machine) is
# copied into the root, so that npm reaches its registry as it does here. Downloaded .deb files
# are shared between runs (DIR/apt-archives) to spare the mirror; everything else is new.
# Exit status: 0 when every run passed.
set -euo pipefail
runs=1
load=0
keep=0
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --load) load="$2"; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    -*) echo "fresh_root: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
dir="${1:-/var/tmp/ss-fresh-root}"
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[ "$(id -u)" = 0 ] || { echo "fresh_root: needs root (debootstrap, mount, chroot)" >&2; exit 2; }
[[ "$runs" =~ ^[1-9][0-9]*$ && "$load" =~ ^[0-9]+$ ]] || { echo "fresh_root: --runs and --load take integers" >&2; exit 2; }
mkdir -p "$dir"
dir="$(cd "$dir" && pwd)"
commit="$(git -C "$repo" rev-parse HEAD)"
[ -z "$(git -C "$repo" status --porcelain --untracked-files=no)" ] ||
  echo "fresh_root: note: uncommitted changes are not part of the check (it clones $commit)"

need=()
command -v debootstrap >/dev/null || need+=(debootstrap)
[ "$load" = 0 ] || command -v stress-ng >/dev/null || need+=(stress-ng)
if [ ${#need[@]} -gt 0 ]; then
  DEBIAN_FRONTEND=noninteractive apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

# The same mirror as this machine's apt, else Debian's.
mirror="${SS_DEBIAN_MIRROR:-$(sed -n 's|^URIs: *\(http[^ ]*/debian\)/*$|\1|p' /etc/apt/sources.list.d/debian.sources 2>/dev/null | head -1)}"
mirror="${mirror:-http://deb.debian.org/debian}"
if [ ! -f "$dir/base/.debootstrap-done" ]; then
  rm -rf "$dir/base"
  echo "fresh_root: debootstrap --variant=minbase bookworm from $mirror"
  debootstrap --variant=minbase bookworm "$dir/base" "$mirror" > "$dir/debootstrap.log" 2>&1 ||
    { tail -20 "$dir/debootstrap.log" >&2; exit 1; }
  rm -f "$dir/base/etc/hosts"  # as minbase makes it (debootstrap may copy the host's)
  touch "$dir/base/.debootstrap-done"
fi
mkdir -p "$dir/apt-archives/partial"

root=""
load_pid=""
mounted() { findmnt -rn -o TARGET | grep -q "^$1\(/\|\$\)"; }
release_root() {  # KEEP: stops what still runs inside, unmounts, deletes the root unless KEEP=1
  local keep_it="${1:-0}"
  [ -n "$root" ] || return 0
  local pid link
  for pid in /proc/[0-9]*; do
    link=$(readlink "$pid/root" 2>/dev/null) || continue
    [ "$link" = "$root" ] && kill -9 "${pid#/proc/}" 2>/dev/null
  done
  for m in var/cache/apt/archives dev sys proc; do
    mountpoint -q "$root/$m" && { umount -R "$root/$m" 2>/dev/null || umount -R -l "$root/$m"; }
  done
  if [ "$keep_it" = 1 ]; then
    echo "fresh_root: kept $root"
  elif mounted "$root"; then
    echo "fresh_root: $root still has mounts; not deleted" >&2
  else
    rm -rf "$root"
  fi
  root=""
}
cleanup() {
  release_root "$keep"
  [ -n "$load_pid" ] && kill "$load_pid" 2>/dev/null && wait "$load_pid" 2>/dev/null
  true
}
trap cleanup EXIT
trap 'exit 130' INT TERM

if [ "$load" -gt 0 ]; then
  stress-ng --cpu "$load" --timeout 0 --quiet &
  load_pid=$!
  echo "fresh_root: stress-ng --cpu $load (pid $load_pid)"
fi

# CI's environment, less everything of this session's: the host's CA settings stay, as there.
chroot_env=(CI=true HOME=/root LANG=C.UTF-8 TERM=dumb
            PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin)
[ -n "${NODE_EXTRA_CA_CERTS:-}" ] && chroot_env+=(NODE_EXTRA_CA_CERTS="$NODE_EXTRA_CA_CERTS")

failed=0
for i in $(seq 1 "$runs"); do
  root="$dir/root-$i"
  log="$dir/run-$i.log"
  rm -rf "$root"
  cp -a "$dir/base" "$root"
  cp /etc/resolv.conf "$root/etc/resolv.conf"  # a new machine has its DNS set up
  mkdir -p "$root/usr/local/share/ca-certificates"  # minbase has no such folder
  for crt in /usr/local/share/ca-certificates/*.crt; do
    [ -f "$crt" ] && cp "$crt" "$root/usr/local/share/ca-certificates/"
  done
  mount -t proc proc "$root/proc"
  mount --rbind /sys "$root/sys"  # with /sys/fs/cgroup, as a booted machine has (slurmd needs it)
  mount --make-rslave "$root/sys"
  mount --rbind /dev "$root/dev"
  mount --make-rslave "$root/dev"
  mount --bind "$dir/apt-archives" "$root/var/cache/apt/archives"
  git clone --quiet --no-checkout "$repo" "$root/root/spreadsense"
  git -C "$root/root/spreadsense" checkout --quiet --detach "$commit"
  echo "fresh_root: run $i of $runs: $commit in $root (log $log); load average $(cut -d' ' -f1-3 /proc/loadavg)"
  t0=$SECONDS
  rc=0
  chroot "$root" /usr/bin/env -i "${chroot_env[@]}" \
    bash -c 'cd /root/spreadsense && bash .ci/run' < /dev/null > "$log" 2>&1 || rc=$?
  secs=$((SECONDS - t0))
  grep -E '^(== |[0-9]+% tests passed|Total Test time)' "$log" | sed 's/^/  /' || true
  if [ "$rc" = 0 ]; then
    echo "fresh_root: run $i passed in $((secs / 60)) min $((secs % 60)) s; load average $(cut -d' ' -f1-3 /proc/loadavg)"
  else
    failed=$((failed + 1))
    echo "fresh_root: run $i FAILED (exit $rc) after $((secs / 60)) min $((secs % 60)) s; the end of $log:"
    tail -40 "$log" | sed 's/^/  /'
  fi
  if [ "$i" = "$runs" ]; then release_root "$keep"; else release_root 0; fi
done
echo "fresh_root: $((runs - failed)) of $runs runs passed"
[ "$failed" = 0 ]
