#include "apps/suremap/outputs/report_html.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "surecore/eval/eval_ate.h"

namespace sure::app {
namespace {

std::string Base64(const void* data, size_t n) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* b = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (size_t i = 0; i < n; i += 3) {
    const unsigned v = (b[i] << 16) | (i + 1 < n ? b[i + 1] << 8 : 0) | (i + 2 < n ? b[i + 2] : 0);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < n ? kAlphabet[(v >> 6) & 63] : '=';
    out += i + 2 < n ? kAlphabet[v & 63] : '=';
  }
  return out;
}

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string Fmt(const char* fmt, double a) {
  return strformat(fmt, a);  // sized to fit: "%.1f" of a large value is long
}

// Nearest-neighbour down-sampling of an h·w·c buffer to at most `max_w` wide.
template <class T>
std::vector<T> Shrink(const std::vector<T>& src, int w, int h, int c, int max_w, int* ow, int* oh) {
  const int step = std::max(1, (w + max_w - 1) / max_w);
  *ow = (w + step - 1) / step, *oh = (h + step - 1) / step;
  std::vector<T> out(static_cast<size_t>(*ow) * *oh * c);
  for (int y = 0; y < *oh; ++y)
    for (int x = 0; x < *ow; ++x)
      for (int k = 0; k < c; ++k)
        out[(static_cast<size_t>(y) * *ow + x) * c + k] =
            src[(static_cast<size_t>(y) * step * w + x * step) * c + k];
  return out;
}

// Depth colour map (near yellow → far purple, a viridis-like ramp), invalid pixels black.
std::string DepthPng(const std::vector<float>& depth, int w, int h, float* lo, float* hi) {
  std::vector<float> valid;
  for (float d : depth)
    if (std::isfinite(d) && d > 0) valid.push_back(d);
  *lo = 0, *hi = 1;
  if (!valid.empty()) {
    std::sort(valid.begin(), valid.end());
    *lo = valid[valid.size() * 2 / 100], *hi = valid[valid.size() * 98 / 100];
    // A constant map: a range of 1 mm, or of one float step where 1 mm is below it (a far depth).
    if (!(*hi > *lo)) *hi = std::max(*lo + 1e-3f, std::nextafter(*lo, INFINITY));
  }
  static const float kRamp[5][3] = {
      {253, 231, 37}, {94, 201, 98}, {33, 145, 140}, {59, 82, 139}, {68, 1, 84}};
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * h * 3, 0);
  for (size_t i = 0; i < depth.size() && i < static_cast<size_t>(w) * h; ++i) {
    const float d = depth[i];
    if (!(std::isfinite(d) && d > 0)) continue;
    const double a = std::clamp((d - *lo) / (*hi - *lo), 0.0f, 1.0f) * 4.0;
    const int k = std::min(3, static_cast<int>(a));
    const double f = a - k;
    for (int c = 0; c < 3; ++c)
      rgb[3 * i + c] = static_cast<uint8_t>((1 - f) * kRamp[k][c] + f * kRamp[k + 1][c]);
  }
  int ow, oh;
  const std::vector<uint8_t> small = Shrink(rgb, w, h, 3, 200, &ow, &oh);
  return EncodePngRgb(ow, oh, small);
}

struct Polyline {
  std::string name, colour, dash;
  std::vector<Eigen::Vector3d> pts;
};

// One SVG view: the points projected on axes (a, b) of `basis` around `centre`, equal aspect.
std::string PlotSvg(const std::string& title, const std::vector<Polyline>& lines,
                    const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& loops,
                    const Eigen::Matrix3d& basis, const Eigen::Vector3d& centre, int a, int b) {
  const double W = 460, H = 360, pad = 28;
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  auto proj = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q = basis.transpose() * (p - centre);
    return Eigen::Vector2d(q[a], q[b]);
  };
  for (const Polyline& l : lines)
    for (const auto& p : l.pts) {
      const Eigen::Vector2d q = proj(p);
      xmin = std::min(xmin, q.x()), xmax = std::max(xmax, q.x());
      ymin = std::min(ymin, q.y()), ymax = std::max(ymax, q.y());
    }
  if (!(xmax >= xmin)) xmin = -1, xmax = 1, ymin = -1, ymax = 1;
  const double span = std::max({xmax - xmin, ymax - ymin, 1e-6});
  const double scale = std::min((W - 2 * pad) / std::max(xmax - xmin, span * 0.05),
                                (H - 2 * pad) / std::max(ymax - ymin, span * 0.05));
  const double cx = 0.5 * (xmin + xmax), cy = 0.5 * (ymin + ymax);
  auto X = [&](double x) { return W / 2 + (x - cx) * scale; };
  auto Y = [&](double y) { return H / 2 - (y - cy) * scale; };
  std::string s = "<figure><svg class=\"plot\" viewBox=\"0 0 " + Fmt("%.0f", W) + " " + Fmt("%.0f", H) +
                  "\"><rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>";
  // Scale bar: the largest power of ten (× 1, 2, 5) under a quarter of the width.
  double bar = std::pow(10.0, std::floor(std::log10((W - 2 * pad) / 4 / scale)));
  for (double m : {5.0, 2.0})
    if (bar * m * scale <= (W - 2 * pad) / 4) {
      bar *= m;
      break;
    }
  s += "<line x1=\"" + Fmt("%.1f", pad) + "\" y1=\"" + Fmt("%.1f", H - 10) + "\" x2=\"" +
       Fmt("%.1f", pad + bar * scale) + "\" y2=\"" + Fmt("%.1f", H - 10) +
       "\" stroke=\"#333\" stroke-width=\"2\"/><text x=\"" + Fmt("%.1f", pad + bar * scale + 6) + "\" y=\"" +
       Fmt("%.1f", H - 6) + "\" font-size=\"11\">" + Fmt("%g", bar) + " m</text>";
  for (const auto& [p, q] : loops) {
    const Eigen::Vector2d u = proj(p), v = proj(q);
    s += "<line x1=\"" + Fmt("%.1f", X(u.x())) + "\" y1=\"" + Fmt("%.1f", Y(u.y())) + "\" x2=\"" +
         Fmt("%.1f", X(v.x())) + "\" y2=\"" + Fmt("%.1f", Y(v.y())) +
         "\" stroke=\"#d62728\" stroke-opacity=\"0.35\" stroke-width=\"0.8\"/>";
  }
  for (const Polyline& l : lines) {
    if (l.pts.empty()) continue;
    std::string d;
    const size_t step = std::max<size_t>(1, l.pts.size() / 4000);
    for (size_t k = 0; k < l.pts.size(); k += step) {
      const Eigen::Vector2d q = proj(l.pts[k]);
      d += (k == 0 ? "M" : "L") + Fmt("%.1f", X(q.x())) + "," + Fmt("%.1f", Y(q.y()));
    }
    s += "<path d=\"" + d + "\" fill=\"none\" stroke=\"" + l.colour + "\" stroke-width=\"1.6\"" +
         (l.dash.empty() ? "" : " stroke-dasharray=\"" + l.dash + "\"") + "/>";
    const Eigen::Vector2d q0 = proj(l.pts.front());
    s += "<circle cx=\"" + Fmt("%.1f", X(q0.x())) + "\" cy=\"" + Fmt("%.1f", Y(q0.y())) +
         "\" r=\"3\" fill=\"" + l.colour + "\"/>";
  }
  s += "</svg><figcaption>" + Escape(title) + "</figcaption></figure>";
  return s;
}

std::string Legend(const std::vector<Polyline>& lines) {
  std::string s = "<p class=\"legend\">";
  for (const Polyline& l : lines)
    s += "<span><svg width=\"28\" height=\"10\"><line x1=\"0\" y1=\"5\" x2=\"28\" y2=\"5\" stroke=\"" +
         l.colour + "\" stroke-width=\"2\"" + (l.dash.empty() ? "" : " stroke-dasharray=\"" + l.dash + "\"") +
         "/></svg> " + Escape(l.name) + "</span>";
  s += "<span><svg width=\"28\" height=\"10\"><line x1=\"0\" y1=\"5\" x2=\"28\" y2=\"5\" stroke=\"#d62728\" "
       "stroke-opacity=\"0.5\"/></svg> accepted loop</span></p>";
  return s;
}

std::string TimelineSvg(const HtmlReportInput& in) {
  const int n = std::max(1, in.frames);
  const double W = 960, left = 70, right = 20, x0 = left, x1 = W - right;
  auto X = [&](double f) { return x0 + (x1 - x0) * f / std::max(1, n - 1); };
  const std::vector<HtmlWindow>& win = in.windows;
  const std::vector<HtmlLoop>& loops = in.loops;
  // Windows on rows (greedy: the first row where they do not overlap), loops as arcs above the frame axis.
  std::vector<int> row_end;
  std::vector<int> row(win.size());
  for (size_t k = 0; k < win.size(); ++k) {
    size_t r = 0;
    while (r < row_end.size() && row_end[r] >= win[k].first) ++r;
    if (r == row_end.size()) row_end.push_back(-1);
    row_end[r] = std::max(win[k].last, win[k].arrived_at);
    row[k] = static_cast<int>(r);
  }
  const int rows = std::max<int>(1, static_cast<int>(std::min<size_t>(row_end.size(), 12)));
  const double arc_h = 90, axis_y = 20 + arc_h, win_y = axis_y + 24, H = win_y + rows * 9 + 30;
  std::string s = "<svg class=\"timeline\" viewBox=\"0 0 " + Fmt("%.0f", W) + " " + Fmt("%.0f", H) +
                  "\"><rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>";
  s += "<text x=\"4\" y=\"" + Fmt("%.1f", axis_y - 30) + "\" font-size=\"11\">loops</text>";
  s += "<text x=\"4\" y=\"" + Fmt("%.1f", win_y + 8) + "\" font-size=\"11\">windows</text>";
  s += "<line x1=\"" + Fmt("%.1f", x0) + "\" y1=\"" + Fmt("%.1f", axis_y) + "\" x2=\"" + Fmt("%.1f", x1) +
       "\" y2=\"" + Fmt("%.1f", axis_y) + "\" stroke=\"#333\"/>";
  const int tick = std::max(1, static_cast<int>(std::pow(10.0, std::floor(std::log10(std::max(1, n / 5))))));
  for (int f = 0; f < n; f += tick)
    s += "<line x1=\"" + Fmt("%.1f", X(f)) + "\" y1=\"" + Fmt("%.1f", axis_y) + "\" x2=\"" +
         Fmt("%.1f", X(f)) + "\" y2=\"" + Fmt("%.1f", axis_y + 5) + "\" stroke=\"#333\"/><text x=\"" +
         Fmt("%.1f", X(f)) + "\" y=\"" + Fmt("%.1f", axis_y + 16) +
         "\" font-size=\"10\" text-anchor=\"middle\">" + std::to_string(f) + "</text>";
  int drawn_rejected = 0;
  for (int pass = 0; pass < 2; ++pass)  // rejected first (underneath), then accepted
    for (const HtmlLoop& l : loops) {
      if (l.accepted != (pass == 1)) continue;
      if (!l.accepted && ++drawn_rejected > 400) continue;
      const double a = X(l.i), b = X(l.j), h = std::min(arc_h, 0.5 * (b - a) + 6);
      s += "<path d=\"M" + Fmt("%.1f", a) + "," + Fmt("%.1f", axis_y) + " Q" + Fmt("%.1f", 0.5 * (a + b)) +
           "," + Fmt("%.1f", axis_y - 2 * h) + " " + Fmt("%.1f", b) + "," + Fmt("%.1f", axis_y) +
           "\" fill=\"none\" " +
           (l.accepted ? "stroke=\"#1f77b4\" stroke-width=\"1.2\"" : "stroke=\"#bbb\" stroke-width=\"0.6\"") +
           "><title>loop " + std::to_string(l.i) + " - " + std::to_string(l.j) + ": " + Escape(l.reason) +
           "</title></path>";
    }
  for (size_t k = 0; k < win.size(); ++k) {
    if (row[k] >= rows) continue;
    const HtmlWindow& w = win[k];
    const double y = win_y + row[k] * 9;
    const char* colour = w.accepted ? "#2ca02c" : "#d62728";
    s += "<rect x=\"" + Fmt("%.1f", X(w.first)) + "\" y=\"" + Fmt("%.1f", y) + "\" width=\"" +
         Fmt("%.1f", std::max(1.5, X(w.last) - X(w.first))) + "\" height=\"6\" fill=\"" + colour +
         "\" fill-opacity=\"0.75\"><title>" + Escape(w.name) + ": frames " + std::to_string(w.first) + "-" +
         std::to_string(w.last) + ", applied after " + std::to_string(w.arrived_at) + ", " +
         (w.accepted ? std::string("accepted") : "rejected: " + w.reason) + "</title></rect>";
    s += "<line x1=\"" + Fmt("%.1f", X(w.arrived_at)) + "\" y1=\"" + Fmt("%.1f", y - 1) + "\" x2=\"" +
         Fmt("%.1f", X(w.arrived_at)) + "\" y2=\"" + Fmt("%.1f", y + 7) + "\" stroke=\"#000\"/>";
  }
  s += "<text x=\"" + Fmt("%.1f", x1) + "\" y=\"" + Fmt("%.1f", H - 6) +
       "\" font-size=\"10\" text-anchor=\"end\">frame index; windows: green accepted, red rejected, tick = "
       "applied; loops: blue accepted, grey rejected</text></svg>";
  return s;
}

const char* kStyle = R"(<style>
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:24px;color:#222;background:#f6f6f4}
h1{font-size:22px;margin:0 0 4px} h2{font-size:17px;margin:26px 0 8px;border-bottom:1px solid #ccc}
table{border-collapse:collapse;font-size:13px;background:#fff} td,th{border:1px solid #ddd;padding:3px 8px;text-align:left}
td.n{text-align:right;font-variant-numeric:tabular-nums}
.plots{display:flex;flex-wrap:wrap;gap:16px} figure{margin:0} figcaption{font-size:12px;color:#555}
svg.plot{width:460px;height:360px;border:1px solid #ddd} svg.timeline{width:100%;max-width:960px;border:1px solid #ddd}
.legend span{margin-right:18px;font-size:13px} .thumbs{display:flex;flex-wrap:wrap;gap:12px}
.thumbs img{image-rendering:pixelated;width:200px;border:1px solid #ccc;display:block}
#cloud{width:720px;height:480px;border:1px solid #ccc;background:#111;cursor:grab} .note{font-size:12px;color:#555}
</style>)";

// WebGL preview: positions (float32 xyz) and colours (uint8 rgb) as base64, orbit with the mouse.
const char* kScript = R"(<script>
(function(){
var errors=[];window.addEventListener('error',function(e){errors.push(String(e.message));document.body.setAttribute('data-errors',errors.join(' | '));});
function b64(s){var b=atob(s),u=new Uint8Array(b.length);for(var i=0;i<b.length;i++)u[i]=b.charCodeAt(i);return u;}
var el=document.getElementById('cloud-data');var note=document.getElementById('cloud-note');
var canvas=document.getElementById('cloud');
if(!el||!canvas){document.body.setAttribute('data-report','ok');return;}
var pos=new Float32Array(b64(el.getAttribute('data-pos')).buffer),col=b64(el.getAttribute('data-col'));
var n=pos.length/3;
var gl=null;try{gl=canvas.getContext('webgl',{preserveDrawingBuffer:true})||canvas.getContext('experimental-webgl');}catch(e){gl=null;}
if(!gl||n===0){note.textContent=(n===0?'No map points.':'WebGL is not available in this browser: no point-cloud preview.');document.body.setAttribute('data-report','ok');return;}
var c=[0,0,0],lo=[1e30,1e30,1e30],hi=[-1e30,-1e30,-1e30];
for(var i=0;i<n;i++)for(var k=0;k<3;k++){var v=pos[3*i+k];c[k]+=v;if(v<lo[k])lo[k]=v;if(v>hi[k])hi[k]=v;}
for(k=0;k<3;k++)c[k]/=n;var ext=Math.max(hi[0]-lo[0],hi[1]-lo[1],hi[2]-lo[2],1e-6);
function sh(t,src){var s=gl.createShader(t);gl.shaderSource(s,src);gl.compileShader(s);return s;}
var prog=gl.createProgram();
gl.attachShader(prog,sh(gl.VERTEX_SHADER,'attribute vec3 p;attribute vec3 c;uniform mat4 m;varying vec3 vc;void main(){gl_Position=m*vec4(p,1.0);gl_PointSize=2.0;vc=c;}'));
gl.attachShader(prog,sh(gl.FRAGMENT_SHADER,'precision mediump float;varying vec3 vc;void main(){gl_FragColor=vec4(vc,1.0);}'));
gl.linkProgram(prog);
if(!gl.getProgramParameter(prog,gl.LINK_STATUS)){note.textContent='WebGL shader setup failed: no preview.';document.body.setAttribute('data-report','ok');return;}
gl.useProgram(prog);
var bp=gl.createBuffer();gl.bindBuffer(gl.ARRAY_BUFFER,bp);gl.bufferData(gl.ARRAY_BUFFER,pos,gl.STATIC_DRAW);
var lp=gl.getAttribLocation(prog,'p');gl.enableVertexAttribArray(lp);gl.vertexAttribPointer(lp,3,gl.FLOAT,false,0,0);
var bc=gl.createBuffer();gl.bindBuffer(gl.ARRAY_BUFFER,bc);gl.bufferData(gl.ARRAY_BUFFER,col,gl.STATIC_DRAW);
var lc=gl.getAttribLocation(prog,'c');gl.enableVertexAttribArray(lc);gl.vertexAttribPointer(lc,3,gl.UNSIGNED_BYTE,true,0,0);
var um=gl.getUniformLocation(prog,'m');
var yaw=0.6,pitch=-0.5,dist=1.6;
function mul(a,b){var r=new Array(16);for(var i=0;i<4;i++)for(var j=0;j<4;j++){var s=0;for(var k=0;k<4;k++)s+=a[k*4+j]*b[i*4+k];r[i*4+j]=s;}return r;}
function draw(){
 var cy=Math.cos(yaw),sy=Math.sin(yaw),cp=Math.cos(pitch),sp=Math.sin(pitch),s=2/ext;
 var T=[1,0,0,0,0,1,0,0,0,0,1,0,-c[0],-c[1],-c[2],1];
 var S=[s,0,0,0,0,-s,0,0,0,0,-s,0,0,0,0,1];
 var Ry=[cy,0,-sy,0,0,1,0,0,sy,0,cy,0,0,0,0,1];
 var Rx=[1,0,0,0,0,cp,sp,0,0,-sp,cp,0,0,0,0,1];
 var V=[1,0,0,0,0,1,0,0,0,0,1,0,0,0,-dist*2,1];
 var a=canvas.width/canvas.height,f=1/Math.tan(0.5),near=0.05,far=100;
 var P=[f/a,0,0,0,0,f,0,0,0,0,(far+near)/(near-far),-1,0,0,2*far*near/(near-far),0];
 var M=mul(P,mul(V,mul(Rx,mul(Ry,mul(S,T)))));
 gl.viewport(0,0,canvas.width,canvas.height);gl.clearColor(0.07,0.07,0.08,1);gl.enable(gl.DEPTH_TEST);
 gl.clear(gl.COLOR_BUFFER_BIT|gl.DEPTH_BUFFER_BIT);gl.uniformMatrix4fv(um,false,new Float32Array(M));gl.drawArrays(gl.POINTS,0,n);
}
var drag=null;
canvas.addEventListener('mousedown',function(e){drag=[e.clientX,e.clientY];canvas.style.cursor='grabbing';});
window.addEventListener('mouseup',function(){drag=null;canvas.style.cursor='grab';});
window.addEventListener('mousemove',function(e){if(!drag)return;yaw+=(e.clientX-drag[0])*0.01;pitch+=(e.clientY-drag[1])*0.01;pitch=Math.max(-1.55,Math.min(1.55,pitch));drag=[e.clientX,e.clientY];draw();});
canvas.addEventListener('wheel',function(e){e.preventDefault();dist*=Math.exp(e.deltaY*0.001);dist=Math.max(0.2,Math.min(20,dist));draw();},{passive:false});
draw();note.textContent=n+' points (a subsample of points.ply): drag to orbit, wheel to zoom.';
document.body.setAttribute('data-report','ok');
})();
</script>)";

}  // namespace

void ReportThumbnails::Offer(int frame, const StreamFrame& f) {
  if (frame % stride_ != 0 || f.w <= 0 || f.h <= 0 || f.depth.size() < static_cast<size_t>(f.w) * f.h) return;
  Thumb t;
  t.frame = frame;
  t.depth_png = DepthPng(f.depth, f.w, f.h, &t.depth_lo, &t.depth_hi);
  if (f.log_var_u.size() == f.depth.size() && f.log_var_v.size() == f.depth.size()) {
    int ow, oh;
    const std::vector<uint8_t> small =
        Shrink(UncertaintyRgb(f.w, f.h, f.log_var_u, f.log_var_v), f.w, f.h, 3, 200, &ow, &oh);
    t.sigma_png = EncodePngRgb(ow, oh, small);
  }
  kept_.push_back(std::move(t));
  if (kept_.size() > 8) {
    stride_ *= 2;
    std::vector<Thumb> keep;
    for (Thumb& k : kept_)
      if (k.frame % stride_ == 0) keep.push_back(std::move(k));
    kept_ = std::move(keep);
  }
}

std::vector<ReportThumbnails::Thumb> ReportThumbnails::Pick(int count) const {
  if (static_cast<int>(kept_.size()) <= count) return kept_;
  std::vector<Thumb> out;
  for (int k = 0; k < count; ++k) out.push_back(kept_[k * (kept_.size() - 1) / (count - 1)]);
  return out;
}

std::vector<std::pair<int, Eigen::Isometry3d>> MatchGroundTruth(const std::vector<double>& stamps,
                                                                const core::Trajectory& gt) {
  std::vector<double> gt_stamps = gt.stamps;
  if (!gt.has_stamps())
    for (size_t g = 0; g < gt.poses.size(); ++g) gt_stamps.push_back(static_cast<double>(g));
  const core::Association a = core::AssociateTimestamps(gt_stamps, stamps);
  std::vector<std::pair<int, Eigen::Isometry3d>> out;
  for (size_t k = 0; k < a.est_index.size(); ++k) out.emplace_back(a.est_index[k], gt.poses[a.ref_index[k]]);
  std::sort(out.begin(), out.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  return out;
}

namespace {

// The raw, corrected and (if given) ground-truth paths; with ground truth each estimate is Sim(3)-aligned to
// it over the matched frames (as the ATE is computed). *note says which frame the plot is in.
std::vector<Polyline> TrajectoryLines(const HtmlReportInput& in, std::string* note) {
  const auto &raw_T = in.raw, &full_T = in.full;
  std::vector<Eigen::Vector3d> raw, full, gt;
  for (const auto& T : raw_T) raw.push_back(T.translation());
  for (const auto& T : full_T) full.push_back(T.translation());
  *note = "poses as estimated (both start at the first raw pose)";
  if (in.gt.size() >= 3) {
    for (const auto& [k, T] : in.gt) gt.push_back(T.translation());
    for (std::vector<Eigen::Vector3d>* est : {&raw, &full}) {
      Eigen::Matrix3Xd a(3, in.gt.size()), b(3, in.gt.size());
      int m = 0;
      for (const auto& [k, T] : in.gt) {
        const int e = k / in.pose_stride;
        if (k % in.pose_stride == 0 && e < static_cast<int>(est->size()))
          a.col(m) = (*est)[e], b.col(m) = T.translation(), ++m;
      }
      if (m < 3) continue;
      const Eigen::Matrix4d S = Eigen::umeyama(a.leftCols(m), b.leftCols(m), true);
      if (!S.allFinite()) continue;
      for (Eigen::Vector3d& q : *est) q = S.topLeftCorner<3, 3>() * q + S.topRightCorner<3, 1>();
    }
    *note = "ground-truth frame; each estimate Sim(3)-aligned to it (Umeyama)";
  }
  std::vector<Polyline> lines = {{"raw", "#ff7f0e", "", raw}, {"corrected", "#1f77b4", "", full}};
  if (!gt.empty()) lines.insert(lines.begin(), Polyline{"ground truth", "#2ca02c", "5,3", gt});
  return lines;
}

// The trajectory section: two views along the principal axes of the reference path (the ground truth if
// given, else the corrected path): 1–2 is the top view, 1–3 the side view; accepted loops drawn between
// corrected poses.
std::string TrajectorySection(const HtmlReportInput& in) {
  std::string frame_note;
  const std::vector<Polyline> lines = TrajectoryLines(in, &frame_note);
  const std::vector<Eigen::Vector3d>& full = lines.back().pts;
  const std::vector<Eigen::Vector3d>& axes = lines.size() == 3 ? lines.front().pts : full;  // gt if given
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& q : axes) centre += q;
  if (!axes.empty()) centre /= static_cast<double>(axes.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& q : axes) cov += (q - centre) * (q - centre).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Matrix3d basis;  // columns: principal axes, largest first
  for (int k = 0; k < 3; ++k) basis.col(k) = es.eigenvectors().col(2 - k);
  if (!basis.allFinite()) basis.setIdentity();
  if (basis.determinant() < 0) basis.col(2) = -basis.col(2);
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> loop_lines;
  const size_t stride = static_cast<size_t>(in.pose_stride);
  for (const HtmlLoop& l : in.loops)
    if (l.accepted && l.i / stride < full.size() && l.j / stride < full.size())
      loop_lines.emplace_back(full[l.i / stride], full[l.j / stride]);
  std::string h = "<h2>Trajectory</h2>\n" + Legend(lines) + "<div class=\"plots\">";
  h += PlotSvg("top view (principal axes 1-2), " + frame_note, lines, loop_lines, basis, centre, 0, 1);
  h += PlotSvg("side view (principal axes 1-3)", lines, loop_lines, basis, centre, 0, 2);
  return h + "</div>\n";
}

std::string SummaryTable(const HtmlReportInput& in) {
  std::string h = "<table>";
  h += "<tr><th>frames</th><td class=\"n\">" + std::to_string(in.frames) + "</td></tr>";
  h += "<tr><th>GN edges accepted / run</th><td class=\"n\">" + std::to_string(in.gn_edges_accepted) + " / " +
       std::to_string(in.gn_edges_run) + "</td></tr>";
  int win_ok = 0;
  for (const HtmlWindow& w : in.windows) win_ok += w.accepted;
  h += "<tr><th>windows accepted / given</th><td class=\"n\">" + std::to_string(win_ok) + " / " +
       std::to_string(in.windows.size()) + "</td></tr>";
  h += "<tr><th>loops accepted / candidates</th><td class=\"n\">" + std::to_string(in.loops_accepted) +
       " / " + std::to_string(in.loops.size()) + "</td></tr>";
  for (const auto& [k, v] : in.facts) h += "<tr><th>" + Escape(k) + "</th><td>" + Escape(v) + "</td></tr>";
  return h + "</table>\n";
}

std::string AteSection(const HtmlReportInput& in) {
  std::string h = "<h2>ATE per stage</h2>\n";
  if (in.ate.empty())
    return h + "<p class=\"note\">No ground truth given: no ATE (pass <code>--gt</code>).</p>\n";
  const double raw_ate = in.ate.front().second;
  h += "<table><tr><th>stage</th><th>ATE-RMSE [m] (Sim(3), frame 0 excluded)</th><th>vs raw</th></tr>";
  for (const auto& [name, v] : in.ate)
    h += "<tr><td>" + Escape(name) + "</td><td class=\"n\">" + Fmt("%.4f", v) + "</td><td class=\"n\">" +
         (raw_ate > 0 ? Fmt("%+.1f %%", 100.0 * (v / raw_ate - 1.0)) : std::string("")) + "</td></tr>";
  return h + "</table>\n";
}

std::string ThumbnailSection(const HtmlReportInput& in) {
  std::string h = "<h2>Depth and uncertainty</h2>\n";
  const std::vector<ReportThumbnails::Thumb> thumbs =
      in.thumbnails ? in.thumbnails->Pick() : std::vector<ReportThumbnails::Thumb>{};
  if (thumbs.empty()) h += "<p class=\"note\">No frames kept.</p>\n";
  h += "<div class=\"thumbs\">";
  for (const auto& t : thumbs) {
    const int frame = t.frame;
    const std::string stamp = in.stamp ? Fmt("%g", in.stamp(frame)) : std::to_string(frame);
    h += "<figure><img alt=\"depth of frame " + stamp + "\" src=\"data:image/png;base64," +
         Base64(t.depth_png.data(), t.depth_png.size()) + "\"><figcaption>depth, frame " + stamp + " (" +
         Fmt("%.2f", t.depth_lo) + " yellow - " + Fmt("%.2f", t.depth_hi) + " purple)</figcaption></figure>";
    if (!t.sigma_png.empty())
      h += "<figure><img alt=\"uncertainty of frame " + stamp + "\" src=\"data:image/png;base64," +
           Base64(t.sigma_png.data(), t.sigma_png.size()) + "\"><figcaption>sigma_geo, frame " + stamp +
           " (blue 0.5 px - red 20 px)</figcaption></figure>";
  }
  return h + "</div>\n";
}

// At most in.max_points map points (every step-th), positions and colours base64-encoded for the script.
std::string PointCloudSection(const HtmlReportInput& in) {
  const int64_t total = in.map_points;
  const int64_t step = std::max<int64_t>(1, (total + in.max_points - 1) / std::max(1, in.max_points));
  std::vector<float> pos;
  std::vector<uint8_t> col;
  int64_t k = 0;
  std::string error;
  if (in.map)
    (void)in.map(  // a spill read error leaves the preview empty (points.ply reports it)
        [&](const Eigen::Vector3f& q, const std::array<uint8_t, 3>& cc) {
          if (k++ % step != 0 || !q.allFinite()) return;
          for (int c = 0; c < 3; ++c) pos.push_back(q[c]);
          col.insert(col.end(), cc.begin(), cc.end());
        },
        &error);
  std::string h = "<h2>Point cloud</h2>\n";
  h += "<canvas id=\"cloud\" width=\"720\" height=\"480\"></canvas><p class=\"note\" id=\"cloud-note\">" +
       std::string(total == 0 ? "No map points (--no-map?)." : "Loading the point cloud ...") + "</p>\n";
  h += "<div id=\"cloud-data\" hidden data-pos=\"" + Base64(pos.data(), pos.size() * sizeof(float)) +
       "\" data-col=\"" + Base64(col.data(), col.size()) + "\"></div>\n";
  return h;
}

}  // namespace

std::string BuildReportHtml(const HtmlReportInput& in) {
  std::string h;
  h.reserve(1 << 20);
  h += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>SURE-Map " +
       Escape(in.command) + " report</title>" + kStyle + "</head><body>\n";
  h += "<h1>SURE-Map report: <code>suremap " + Escape(in.command) + "</code></h1>\n";
  h += SummaryTable(in);
  h += TrajectorySection(in);
  h += AteSection(in);
  h += "<h2>Timeline</h2>\n" + TimelineSvg(in) + "\n";
  h += ThumbnailSection(in);
  h += PointCloudSection(in);
  h += kScript;
  h += "\n</body></html>\n";
  return h;
}

Status WriteReportHtml(const OutputDir& out, const HtmlReportInput& in) {
  return out.Write("report.html", BuildReportHtml(in));
}

}  // namespace sure::app
