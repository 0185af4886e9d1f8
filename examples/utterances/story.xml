<?xml version="1.0" encoding="UTF-8"?>
<!-- About a minute of speech with many gestures of every category: the synthesis benchmark. -->
<utterance id="story">
  <theme><function name="greeting" activation="0.9"><emphasis>Hello</emphasis></function> and welcome, everyone.</theme>
  <rheme>Today I want to tell you about a <function name="size:small" activation="0.7"><emphasis>tiny</emphasis> village</function> by the sea.</rheme>
  <theme>The people there were fishermen,</theme>
  <rheme>and every <function name="emphasis" activation="0.5"><emphasis>morning</emphasis></function> they went out on the water, <emphasis>rain</emphasis> or <emphasis>shine</emphasis>.</rheme>
  <theme>One day, an old fisherman</theme>
  <rheme>caught a <function name="size:big" activation="0.9"><emphasis>gigantic</emphasis> fish</function>, bigger than his boat.</rheme>
  <theme>He called to his friends,</theme>
  <rheme><function name="deictic:there" activation="0.8">look <emphasis>there</emphasis></function>, in the net!</rheme>
  <theme>His friends came running,</theme>
  <rheme>but <function name="negation" activation="0.8"><emphasis>nobody</emphasis></function> could pull it out alone.</rheme>
  <theme>So they worked together,</theme>
  <rheme><function name="process" activation="0.6">pulling and <emphasis>pulling</emphasis></function>, hour after <emphasis>hour</emphasis>.</rheme>
  <theme>At last, the fish came up,</theme>
  <rheme>round and shining, <function name="shape:round" activation="0.7">like a <emphasis>moon</emphasis></function> from the deep.</rheme>
  <theme>The fisherman said,</theme>
  <rheme><function name="stop" activation="0.8"><emphasis>wait</emphasis></function>, we should let it go.</rheme>
  <theme>His friends were not sure,</theme>
  <rheme><function name="certainty:uncertain" activation="0.6">maybe he was <emphasis>right</emphasis></function>, maybe not.</rheme>
  <theme>But in the end, they agreed,</theme>
  <rheme>and <function name="approval" activation="0.7">it was a <emphasis>good</emphasis> choice</function>.</rheme>
  <theme>Since that day,</theme>
  <rheme>the village has had <function name="direction:up" activation="0.6">more and <emphasis>more</emphasis> fish</function> every year.</rheme>
  <theme>And <function name="deictic:you" activation="0.7"><emphasis>you</emphasis></function>, my friends,</theme>
  <rheme>can visit it <function name="inform" activation="0.5">any <emphasis>time</emphasis></function> you like.</rheme>
  <theme>I have been there myself,</theme>
  <rheme><function name="deictic:self" activation="0.6"><emphasis>I</emphasis></function> have seen the boats and the nets.</rheme>
  <theme>Everything there is</theme>
  <rheme><function name="ok" activation="0.6"><emphasis>perfect</emphasis></function>, the food, the people, the light.</rheme>
  <theme>So, if you travel this summer,</theme>
  <rheme>go <emphasis>there</emphasis>, and say hello from me.</rheme>
  <theme><function name="farewell" activation="0.8"><emphasis>Goodbye</emphasis></function>, and thank you for listening.</theme>
</utterance>
