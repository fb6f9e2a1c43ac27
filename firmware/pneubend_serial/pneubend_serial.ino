// pneubend serial board: the rig side of pneubend's `serial` backend (docs/serial-protocol.md).
//
// Hardware (as the emulator models it): a board with a 12-bit ADC on a 3.3 V reference
// (Arduino Zero / MKR / Due class), the bend sensor on A0 and the pressure sensor on A1,
// each through a 1:2 divider (0-6.6 V at the connector); the valve driven by an MCP4725
// 12-bit I2C DAC (0-5 V) and a x2 non-inverting amplifier (0-10 V). USB serial to the host.
//
// Every tick of the timer: apply the latest command, sample both inputs, send SAMPLE.
// No valid frame from the host for watchdog_ms while streaming: vent, flag every sample.

#include <Wire.h>

static const uint8_t SYNC = 0xA5;
static const uint8_t MAX_PAYLOAD = 32;
static const uint8_t PROTOCOL_VERSION = 1;
static const uint16_t BOARD_ID = 0x0001;

enum : uint8_t { START = 0x01, COMMAND = 0x02, VENT = 0x03, STOP = 0x04, PING = 0x05, HEARTBEAT = 0x06 };
enum : uint8_t { SAMPLE = 0x10, HELLO = 0x11 };
enum : uint8_t { FLAG_STREAMING = 0x01, FLAG_WATCHDOG_VENTED = 0x02, FLAG_VENTING = 0x04 };

static const uint8_t ANGLE_PIN = A0;
static const uint8_t PRESSURE_PIN = A1;
static const uint8_t DAC_ADDRESS = 0x62;         // MCP4725
static const float ADC_FULL_SCALE_V = 6.6f;      // 3.3 V reference behind a 1:2 divider
static const float DAC_FULL_SCALE_V = 10.0f;     // 5 V DAC, x2 amplifier
static const uint16_t VENT_MV = 0;               // the valve's exhaust (MPYE-5: 0 V)

static bool streaming = false;
static uint8_t flags = 0;
static uint32_t tick = 0, period_us = 2000, next_tick_us = 0;
static uint32_t watchdog_us = 100000, last_rx_us = 0;
static uint16_t valve_mv = VENT_MV, command_mv = VENT_MV, late_commands = 0, rx_errors = 0;
static bool have_command = false;
static uint32_t command_tick = 0;
static uint8_t tx_seq = 0;

// CRC-16/CCITT-FALSE: polynomial 0x1021, initial 0xFFFF; check value 0x29B1 for "123456789".
static uint16_t crc16(const uint8_t *data, uint8_t length, uint16_t crc = 0xFFFF) {
  for (uint8_t i = 0; i < length; ++i) {
    crc ^= (uint16_t)data[i] << 8;
    for (uint8_t bit = 0; bit < 8; ++bit) crc = (crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1;
  }
  return crc;
}

static void send_frame(uint8_t type, const uint8_t *payload, uint8_t length) {
  uint8_t frame[4 + MAX_PAYLOAD + 2] = {SYNC, type, tx_seq++, length};
  memcpy(frame + 4, payload, length);
  uint16_t crc = crc16(frame + 1, 3 + length);
  frame[4 + length] = crc >> 8;
  frame[5 + length] = crc & 0xFF;
  Serial.write(frame, 6 + length);
}

static void put_u16(uint8_t *at, uint16_t v) { at[0] = v & 0xFF; at[1] = v >> 8; }
static void put_u32(uint8_t *at, uint32_t v) { put_u16(at, v & 0xFFFF); put_u16(at + 2, v >> 16); }
static uint16_t get_u16(const uint8_t *at) { return at[0] | (uint16_t)at[1] << 8; }
static uint32_t get_u32(const uint8_t *at) { return get_u16(at) | (uint32_t)get_u16(at + 2) << 16; }

static void send_hello() {
  uint8_t payload[4] = {PROTOCOL_VERSION, streaming};
  put_u16(payload + 2, BOARD_ID);
  send_frame(HELLO, payload, sizeof payload);
}

static void write_valve_mv(uint16_t mv) {
  valve_mv = mv;
  uint32_t code = (uint32_t)mv * 4095UL / (uint32_t)(DAC_FULL_SCALE_V * 1000.0f);
  if (code > 4095) code = 4095;
  Wire.beginTransmission(DAC_ADDRESS);
  Wire.write(0x40);  // write DAC register
  Wire.write(code >> 4);
  Wire.write((code & 0x0F) << 4);
  Wire.endTransmission();
}

static uint16_t read_100uv(uint8_t pin) {
  return (uint16_t)(analogRead(pin) * (ADC_FULL_SCALE_V * 10000.0f / 4095.0f) + 0.5f);
}

static void vent() {
  flags |= FLAG_VENTING;
  have_command = false;
  write_valve_mv(VENT_MV);
}

static void handle_frame(uint8_t type, const uint8_t *payload, uint8_t length) {
  last_rx_us = micros();
  switch (type) {
    case PING: send_hello(); break;
    case START:
      if (length != 4) return;
      period_us = get_u16(payload);
      watchdog_us = (uint32_t)get_u16(payload + 2) * 1000UL;
      streaming = true; flags = 0; tick = 0xFFFFFFFFUL; late_commands = 0;  // the first sample is tick 0
      rx_errors = 0; have_command = false;
      write_valve_mv(VENT_MV);
      next_tick_us = micros() + period_us;
      break;
    case COMMAND:
      if (length != 6 || !streaming || (flags & FLAG_VENTING)) return;
      command_tick = get_u32(payload);
      command_mv = get_u16(payload + 4);
      have_command = true;
      break;
    case VENT: vent(); break;
    case STOP: streaming = false; flags = 0; write_valve_mv(VENT_MV); have_command = false; break;
    case HEARTBEAT: break;
  }
}

// The receiver: sync, header, payload, CRC; on a bad CRC or length, resume the search after the sync byte.
static uint8_t rx[4 + MAX_PAYLOAD + 2];
static uint8_t rx_length = 0;

static void receive() {
  while (Serial.available()) {
    rx[rx_length++] = Serial.read();
    for (;;) {
      uint8_t start = 0;
      while (start < rx_length && rx[start] != SYNC) ++start;
      if (start) { memmove(rx, rx + start, rx_length - start); rx_length -= start; }
      if (rx_length < 4) break;
      uint8_t length = rx[3];
      bool bad = length > MAX_PAYLOAD;
      if (!bad) {
        if (rx_length < 6 + length) break;
        uint16_t crc = (uint16_t)rx[4 + length] << 8 | rx[5 + length];
        bad = crc16(rx + 1, 3 + length) != crc;
        if (!bad) {
          handle_frame(rx[1], rx + 4, length);
          memmove(rx, rx + 6 + length, rx_length - 6 - length);
          rx_length -= 6 + length;
          continue;
        }
      }
      ++rx_errors;  // drop the sync byte and search again
      memmove(rx, rx + 1, rx_length - 1);
      --rx_length;
    }
  }
}

static void send_sample() {
  uint8_t payload[15];
  put_u32(payload, tick);
  put_u16(payload + 4, read_100uv(ANGLE_PIN));
  put_u16(payload + 6, read_100uv(PRESSURE_PIN));
  put_u16(payload + 8, valve_mv);
  put_u16(payload + 10, late_commands);
  put_u16(payload + 12, rx_errors);
  payload[14] = flags | FLAG_STREAMING;
  send_frame(SAMPLE, payload, sizeof payload);
}

void setup() {
  Wire.begin();
  write_valve_mv(VENT_MV);  // vent first: the board may have restarted mid-run
  analogReadResolution(12);
  Serial.begin(1000000);
  send_hello();
}

void loop() {
  receive();
  if (!streaming || (int32_t)(micros() - next_tick_us) < 0) return;
  next_tick_us += period_us;
  if (!(flags & FLAG_VENTING) && micros() - last_rx_us > watchdog_us) {
    flags |= FLAG_WATCHDOG_VENTED;
    vent();
  }
  if (!(flags & FLAG_VENTING)) {
    // A late tick: it begins without the command answering the previous sample (the valve holds).
    // Before the loop's first command the host is waiting at vent, and nothing is late.
    if (have_command && command_tick < tick) ++late_commands;
    if (have_command) write_valve_mv(command_mv);
  }
  ++tick;
  send_sample();
}
