// fs-ecu's shim around panda's safety code as the pinned opendbc package ships it
// (opendbc/safety/safety.h and its modes). panda's firmware provides the microsecond timer and
// the 1 Hz tick; this file provides them from a log's timestamps, and plain-typed entry points
// so that cffi's ABI mode needs no declaration of panda's bit-field structs.
#include <stdint.h>
#include <stdbool.h>
#include <stddef.h>

static uint32_t fs_timer_us = 0U;
uint32_t microsecond_timer_get(void);
uint32_t microsecond_timer_get(void) { return fs_timer_us; }

#include "opendbc/safety/can.h"
#include "opendbc/safety/safety.h"

// A classic or FD frame as panda's CAN driver hands it to the hooks; false for a length no DLC has.
static bool fs_packet(CANPacket_t *p, uint8_t bus, uint32_t addr, bool extended, const uint8_t *data, uint8_t len) {
  int dlc = -1;
  for (int i = 0; i < 16; i++) {
    if (dlc_to_len[i] == len) { dlc = i; break; }
  }
  if ((dlc < 0) || (bus > 7U)) { return false; }
  *p = (CANPacket_t){0};
  p->fd = (len > 8U) ? 1U : 0U;
  p->bus = bus;
  p->data_len_code = (unsigned char)dlc;
  p->extended = extended ? 1U : 0U;
  p->addr = addr;
  for (int i = 0; i < len; i++) { p->data[i] = data[i]; }
  return true;
}

int fs_init(uint16_t mode, uint16_t param, int alt_experience) {
  alternative_experience = alt_experience;
  return set_safety_hooks(mode, param);
}

void fs_set_timer(uint32_t t_us) { fs_timer_us = t_us; }

// panda's 1 Hz tick handler: the count the relay check waits on, then the RX-check lag test.
void fs_tick(void) {
  safety_mode_cnt += 1U;
  safety_tick(&current_safety_config);
}

// 1: valid / allowed, 0: invalid / blocked, -1: no such frame (bus > 7, length without a DLC).
int fs_rx(uint8_t bus, uint32_t addr, bool extended, const uint8_t *data, uint8_t len) {
  CANPacket_t p;
  if (!fs_packet(&p, bus, addr, extended, data, len)) { return -1; }
  return safety_rx_hook(&p) ? 1 : 0;
}

int fs_tx(uint8_t bus, uint32_t addr, bool extended, const uint8_t *data, uint8_t len) {
  CANPacket_t p;
  if (!fs_packet(&p, bus, addr, extended, data, len)) { return -1; }
  return safety_tx_hook(&p) ? 1 : 0;
}

int fs_fwd(int bus, int addr) { return safety_fwd_hook(bus, addr); }

// every RX check seen, on time, with a valid checksum, counter and quality flag
bool fs_rx_checks_valid(void) {
  if (current_safety_config.rx_checks_len <= 0) { return false; }
  for (int i = 0; i < current_safety_config.rx_checks_len; i++) {
    const RxStatus s = current_safety_config.rx_checks[i].status;
    if (!s.msg_seen || s.lagging || !s.valid_checksum || (s.wrong_counters >= MAX_WRONG_COUNTERS) ||
        !s.valid_quality_flag) {
      return false;
    }
  }
  return true;
}

bool fs_controls_allowed(void) { return controls_allowed; }
bool fs_longitudinal_allowed(void) { return get_longitudinal_allowed(); }
bool fs_relay_malfunction(void) { return relay_malfunction; }
bool fs_rx_checks_invalid(void) { return safety_rx_checks_invalid; }
bool fs_cruise_engaged_prev(void) { return cruise_engaged_prev; }
bool fs_gas_pressed_prev(void) { return gas_pressed_prev; }
bool fs_brake_pressed_prev(void) { return brake_pressed_prev; }
bool fs_vehicle_moving(void) { return vehicle_moving; }
uint32_t fs_safety_mode_cnt(void) { return safety_mode_cnt; }
