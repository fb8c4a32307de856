// OpenEXR I/O for G-buffers and environment maps (OpenEXR 3.1, FLOAT channels, ZIP compression).
//
// A G-buffer is written as ONE multi-channel EXR whose channels are named (sorted by OpenEXR):
//   P.X P.Y P.Z        world position            (GBuffer::position)
//   N.X N.Y N.Z        world shading normal      (GBuffer::normal)
//   Nv.X Nv.Y Nv.Z     view-space shading normal (GBuffer::normal_view)
//   Kd.R Kd.G Kd.B     diffuse reflectance       (GBuffer::kd)
//   Ks.R Ks.G Ks.B     specular reflectance      (GBuffer::ks)
//   Ns                 Phong exponent            (GBuffer::ns)
//   L.R L.G L.B        radiance, premultiplied   (GBuffer::radiance)
//   A                  alpha                     (GBuffer::alpha)
//   shadow             ground shadow             (GBuffer::shadow)
//   material part triangle   ids as floats (exact below 2^24; -1 = none)
//   mask               0 / 1
//   depth              camera z (+inf where nothing was hit)
// plus the camera as header attributes viewaug.K (M33d), viewaug.R (M33d), viewaug.t (V3d), so
// ReadGBufferExr(WriteGBufferExr(g)) == g bit for bit.
#pragma once

#include <map>
#include <string>

#include <opencv2/core.hpp>

#include "augment/render/gbuffer.h"

namespace viewaug {

// Writes `g` to `path` (atomically: temporary name, then rename). Throws InputError naming the
// path when it cannot be written; requires every plane of g to have the camera's size.
void WriteGBufferExr(const std::string& path, const GBuffer& g);

// Reads a file written by WriteGBufferExr. Throws InputError("PATH: ...") when the file is
// missing, not an EXR, or lacks one of the channels above.
GBuffer ReadGBufferExr(const std::string& path);

// Every channel of an EXR file as a CV_32F plane (data window size), keyed by channel name.
// Throws InputError("PATH: ...") on a missing or corrupt file.
std::map<std::string, cv::Mat> ReadExrChannels(const std::string& path);

// Writes named CV_32F planes of one size as FLOAT channels (ZIP), atomically.
void WriteExrChannels(const std::string& path, const std::map<std::string, cv::Mat>& planes);

// Reads the R, G, B channels of an EXR (any pixel type) as CV_32FC3 in R, G, B order (not
// OpenCV's BGR), rows top to bottom. Throws InputError("PATH: ...") when it cannot, or when
// the file has no R, G and B channels.
cv::Mat ReadRgbExr(const std::string& path);

}  // namespace viewaug
