<?xml version="1.0" encoding="UTF-8"?>
<!-- Word timings given in the file (e.g. from a TTS engine or a recording), so the speech-timing
     model is not used: the stroke of each gesture ends on its stressed word at these times. -->
<utterance id="timed">
  <rheme>
    <w start="0.30" end="0.52">Look</w> <w start="0.52" end="0.70">at</w>
    <function name="deictic:there" activation="0.9"><emphasis><w start="0.80" end="1.20">that</w></emphasis></function>
    <w start="1.25" end="1.80">tower</w>.
  </rheme>
  <rheme>
    <w start="2.60" end="2.80">It</w> <w start="2.80" end="3.00">is</w>
    <function name="direction:up" activation="0.8" spc="0.4"><emphasis><w start="3.10" end="3.60">rising</w></emphasis></function>
    <w start="3.60" end="3.80">so</w> <emphasis><w start="3.90" end="4.40">fast</w></emphasis>.
  </rheme>
</utterance>
