// Local east/north metres → WGS-84 lat/lon, for the cursor readout only (the dashboard server
// does every conversion that goes to the robot). A tangent plane at the origin, which matches
// altar.geo.LocalFrame to a few millimetres within a few km.
"use strict";
const AltarGeo = (() => {
  const A = 6378137.0;                 // WGS-84 semi-major axis, m
  const F = 1 / 298.257223563;
  const E2 = F * (2 - F);
  const RAD = Math.PI / 180;

  function toEcef(latDeg, lonDeg) {
    const p = latDeg * RAD, l = lonDeg * RAD;
    const n = A / Math.sqrt(1 - E2 * Math.sin(p) ** 2);
    return [n * Math.cos(p) * Math.cos(l), n * Math.cos(p) * Math.sin(l), n * (1 - E2) * Math.sin(p)];
  }

  function fromEcef(x, y, z) {
    const lon = Math.atan2(y, x);
    const p = Math.hypot(x, y);
    let lat = Math.atan2(z, p * (1 - E2));
    for (let i = 0; i < 6; i++) {
      const n = A / Math.sqrt(1 - E2 * Math.sin(lat) ** 2);
      const h = p / Math.cos(lat) - n;
      lat = Math.atan2(z, p * (1 - E2 * n / (n + h)));
    }
    return [lat / RAD, lon / RAD];
  }

  // (x east, y north) metres around (lat0, lon0) → [lat, lon] degrees.
  function localToLatLon(lat0, lon0, x, y) {
    const p = lat0 * RAD, l = lon0 * RAD;
    const [x0, y0, z0] = toEcef(lat0, lon0);
    const east = [-Math.sin(l), Math.cos(l), 0];
    const north = [-Math.sin(p) * Math.cos(l), -Math.sin(p) * Math.sin(l), Math.cos(p)];
    return fromEcef(x0 + x * east[0] + y * north[0],
                    y0 + x * east[1] + y * north[1],
                    z0 + x * east[2] + y * north[2]);
  }

  return { localToLatLon };
})();
