# Copyright 2026 The imu_dcm_fusion authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The CDR wire form of messages made of a ``std_msgs/Header`` and float64 fields.

``sensor_msgs/Imu`` is a header followed by 37 float64 (orientation x, y,
z, w; its covariance; angular velocity; its covariance; linear
acceleration; its covariance) and ``geometry_msgs/Vector3Stamped`` a header
followed by 3.  The node reads and writes them in this form through raw
subscriptions and publishers: rclpy's conversion between the wire bytes and
Python message objects costs more per message than the filter step.

Layout (XCDR1, what ROS 2 middlewares write for these types): a 4-byte
encapsulation header (``00 01`` little endian, ``00 00`` big endian, two
option bytes), then, with offsets counted from its end, the stamp's int32
``sec`` and uint32 ``nanosec``, the frame_id as a uint32 length that counts
a terminating NUL and its bytes, padding to a multiple of 8, and the
float64 fields.  No ROS import here: the tests check it against rclpy's and
rosbags' serialisation.
"""

import struct

IMU_FLOAT64_COUNT = 37
VECTOR3_STAMPED_FLOAT64_COUNT = 3

#: Slices of the 37 float64 of a ``sensor_msgs/Imu`` (orientation x, y, z, w come first).
IMU_ANGULAR_VELOCITY = slice(13, 16)
IMU_ANGULAR_VELOCITY_COVARIANCE = slice(16, 25)
IMU_LINEAR_ACCELERATION = slice(25, 28)
IMU_LINEAR_ACCELERATION_COVARIANCE = slice(28, 37)

_ENCAPSULATION_HEADER_SIZE = 4
_BYTE_ORDER = {b'\x00\x01': '<', b'\x00\x00': '>'}
_LITTLE_ENDIAN_CDR = b'\x00\x01\x00\x00'
_STAMP_AND_LENGTH = {order: struct.Struct(order + 'iII') for order in _BYTE_ORDER.values()}
_STAMP = struct.Struct('<iI')


class MalformedMessage(ValueError):
    """Bytes that are not a CDR message of the expected layout."""


def _float64_offset(frame_id_length):
    # The string starts 12 bytes into the body; float64 are aligned to 8 there.
    return _ENCAPSULATION_HEADER_SIZE + ((12 + frame_id_length + 7) & ~7)


class StampedFloat64Codec:
    """Encode and decode one message type: a header followed by ``count`` float64.

    Parameters
    ----------
    count : int
        Number of float64 after the header (:data:`IMU_FLOAT64_COUNT`,
        :data:`VECTOR3_STAMPED_FLOAT64_COUNT`).
    frame_id : str
        The frame_id that :meth:`encode` writes.

    """

    def __init__(self, count, frame_id):
        self.count = count
        self._float64 = {order: struct.Struct(f'{order}{count}d')
                         for order in _BYTE_ORDER.values()}
        name = frame_id.encode('utf-8') + b'\x00'
        self._offset = _float64_offset(len(name))
        self._buffer = bytearray(self._offset + 8 * count)
        self._buffer[:_ENCAPSULATION_HEADER_SIZE] = _LITTLE_ENDIAN_CDR
        struct.pack_into('<I', self._buffer, 12, len(name))
        self._buffer[16:16 + len(name)] = name

    def encode(self, sec, nanosec, values):
        """Return the little-endian CDR bytes of a message.

        Parameters
        ----------
        sec, nanosec : int
            The header stamp.
        values : sequence of float
            The ``count`` float64 fields in message order.

        """
        buffer = self._buffer
        _STAMP.pack_into(buffer, _ENCAPSULATION_HEADER_SIZE, sec, nanosec)
        self._float64['<'].pack_into(buffer, self._offset, *values)
        return bytes(buffer)

    def decode(self, data):
        """Return ``(sec, nanosec, frame_id, values)`` of CDR bytes, either byte order.

        ``frame_id`` is returned as bytes (without the NUL): comparing it
        needs no decoding.  Bytes after the last field are ignored, as
        middlewares may pad.

        Raises
        ------
        MalformedMessage
            On another encapsulation, a frame_id without its terminating
            NUL or running past the end, or too few bytes for the fields.

        """
        order = _BYTE_ORDER.get(bytes(data[:2]))
        if order is None:
            raise MalformedMessage(f'encapsulation {bytes(data[:2]).hex()} is not plain CDR')
        size = len(data)
        if size < 16:
            raise MalformedMessage(f'{size} bytes: too short for a header')
        sec, nanosec, length = _STAMP_AND_LENGTH[order].unpack_from(data, 4)
        end = 16 + length
        if length == 0 or end > size or data[end - 1] != 0:
            raise MalformedMessage(f'frame_id of length {length} is not a NUL-terminated '
                                   f'string within the {size} bytes')
        offset = _float64_offset(length)
        if offset + 8 * self.count > size:
            raise MalformedMessage(f'{size} bytes: too short for {self.count} float64 fields')
        return sec, nanosec, bytes(data[16:end - 1]), self._float64[order].unpack_from(
            data, offset)
