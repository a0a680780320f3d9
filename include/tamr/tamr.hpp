#pragma once
// tamr's stable C++ facade, all of it (docs/api.md): link tamr::api.
//
//   auto c = tamr::Container::open("scan.tamr");
//   tamr::Region region;                    // level 0, stored rank, whole level
//   region.level = 1;
//   region.box = {{0, 0, 0}, {64, 64, 32}};  // level voxels, end exclusive
//   std::vector<float> voxels(64 * 64 * 32);
//   c.read(region, voxels);
//
//   tamr::CompressOptions options;
//   options.psnr = 50;                      // the rate–distortion mode
//   tamr::compress("scan.nrrd", "scan.tamr", options);

#include "tamr/api/compress.hpp"
#include "tamr/api/container.hpp"
#include "tamr/config.hpp"
#include "tamr/core/version.hpp"
