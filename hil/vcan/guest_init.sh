#!/bin/busybox sh
# /init of the fs-ecu vcan VM (hil/vcan). Runs as PID 1 from a busybox-static initramfs:
# mounts the host / read-only over 9p, puts tmpfs overlays on the writable dirs (so guest
# writes never reach the host), forwards kernel module autoload into the host root, runs
# /run/xfer/cmd in that root and hands its exit status back through the 9p share "xfer".
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev
for m in $(cat /mods/order); do insmod /mods/$m || echo "vcan-init: insmod $m failed"; done
arg() { tr ' ' '\n' < /proc/cmdline | sed -n "s/^$1=//p"; }
die() { echo "vcan-init: $*"; poweroff -f; }
R=/newroot
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=512000,cache=loose hostroot $R || die "9p mount of the host / failed"
for d in $(arg vm.ovl | tr ':' ' '); do
  [ -d $R$d ] || continue
  mkdir -p /ovl$d && mount -t tmpfs tmpfs /ovl$d && mkdir -p /ovl$d/u /ovl$d/w || die "tmpfs for $d failed"
  mount -t overlay overlay -o lowerdir=$R$d,upperdir=/ovl$d/u,workdir=/ovl$d/w $R$d || die "overlay on $d failed"
done
mount -t proc proc $R/proc; mount -t sysfs sys $R/sys; mount -t devtmpfs dev $R/dev
mkdir -p $R/dev/pts $R/dev/shm; mount -t devpts devpts $R/dev/pts; mount -t tmpfs shm $R/dev/shm
mount -t tmpfs run $R/run && mkdir -p $R/run/xfer || die "tmpfs on /run failed"
mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000 xfer $R/run/xfer || die "9p mount of xfer failed"
# The host root has no modules for this kernel: bind the cached, extracted tree in.
MODS=$(arg vm.mods); K=$(uname -r)
mkdir -p $R/usr/lib/modules/$K && mount --bind $R$MODS $R/usr/lib/modules/$K || die "module tree bind failed"
ip link set lo up 2>/dev/null
# Autoload (AF_CAN -> can.ko, can-raw.ko, can-bcm.ko) runs the helper from the initramfs root:
# forward it into the host root, where kmod's modprobe and the bound module tree are.
printf '#!/bin/sh\nexec /bin/chroot /newroot /sbin/modprobe "$@"\n' > /bin/modprobe-newroot
chmod +x /bin/modprobe-newroot; echo /bin/modprobe-newroot > /proc/sys/kernel/modprobe
hostname fs-ecu-vcan
OUT=/dev/hvc0; [ -e $OUT ] || OUT=/dev/console
stty -F $OUT -onlcr 2>/dev/null
echo booted > $R/run/xfer/started
chroot $R /bin/sh /run/xfer/cmd < /dev/null > $OUT 2>&1
echo $? > $R/run/xfer/rc
sync
poweroff -f
